"""Benchmarks that print numbers: ``peakforce-bench`` (CM planner, :mod:`.planner`),
``peakforce-bench-pipeline`` (robot pipeline, :mod:`.pipeline`), ``peakforce-bench-service``
(ROS service round trip, :mod:`.service`), ``peakforce-bench-idle`` (CPU of the idle nodes,
:mod:`.idle`; these two need ROS), ``peakforce-bench-random`` (random UR5/Panda/two-link maneuvers
against min-jerk, TOPP-RA and OMPL + TOPP-RA, :mod:`.random_maneuvers`)."""
