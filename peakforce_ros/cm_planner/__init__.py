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

import importlib

from peakforce_ros.cm_planner.cm_plan import CMPlan
from peakforce_ros.cm_planner.options import PlannerOptions
from peakforce_ros.cm_planner.problem import CMProblem, ViaConstraint

__all__ = ["CMProblem", "ViaConstraint", "PlannerOptions", "CMPlan", "plan", "minimum_time", "via_time_curve"]

#: Imported on first use (PEP 562): the solvers (scipy, clarabel, highspy) stay out of processes that only
#: need the problem's types, e.g. a ROS client converting messages (half its objects, and so half the cost
#: of each of its full garbage collections, which set the service round trip's p99).
_SOLVING = {"plan": "planner", "minimum_time": "planner", "via_time_curve": "planner"}


def __getattr__(name):
    if name in _SOLVING:
        value = getattr(importlib.import_module(f"{__name__}.{_SOLVING[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
