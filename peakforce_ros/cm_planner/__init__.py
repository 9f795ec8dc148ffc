"""The CM-space planner: minimal peak base force trajectories of the robot's centre of mass.

Pure numerics (numpy, scipy, clarabel). Layout:

- :mod:`.problem`: the problem (:class:`CMProblem`, :class:`ViaConstraint`), validated on entry.
- :mod:`.options`: :class:`PlannerOptions` (method and resolutions).
- :mod:`.transcription`: controls -> affine CM states, constraint rows (ZOH or Euler).
- :mod:`.peak_bounds`: ``|u - g| <= M`` as cones or as the paper's inscribed polygon.
- :mod:`.backends`: Clarabel (cones) and HiGHS (LP) behind one ``solve(program)``.
- :mod:`.methods`: exact, lp and paper (bisection) for fixed via times.
- :mod:`.via_search`: via-time grid and bounded 1-D search.
- :mod:`.planner`: :func:`plan` and :func:`minimum_time`; :mod:`.cm_plan`: :class:`CMPlan`.
"""

from peakforce_ros.cm_planner.cm_plan import CMPlan
from peakforce_ros.cm_planner.options import PlannerOptions
from peakforce_ros.cm_planner.planner import minimum_time, plan, via_time_curve
from peakforce_ros.cm_planner.problem import CMProblem, ViaConstraint

__all__ = ["CMProblem", "ViaConstraint", "PlannerOptions", "CMPlan", "plan", "minimum_time", "via_time_curve"]
