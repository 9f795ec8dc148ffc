"""Scenarios: one loader and schema for CM-space and robot scenarios, and the paper's constants.

- :mod:`peakforce_ros.scenarios.files`: reading a scenario file, the shared key checks and
  planner-block resolution, and where the shipped scenarios and data files live;
- :mod:`peakforce_ros.scenarios.cm`: CM-space scenarios (:class:`CMScenario`);
- :mod:`peakforce_ros.scenarios.robot`: robot scenarios (:class:`RobotScenario`, Pinocchio);
- :mod:`peakforce_ros.scenarios.paper`: the paper's two-link maneuver (start, goal, duration, CM via).

This package sits above ``cm_planner`` and ``robot`` and imports them; neither imports it.
Nothing is imported here, so that ``scenarios.paper`` stays free of Pinocchio.
"""
