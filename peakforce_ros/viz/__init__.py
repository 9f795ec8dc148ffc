"""Figures (matplotlib, PNG files): they plot the data they are given and plan nothing.

:mod:`.cm_figures` draws the paper's figures of a CM plan, :mod:`.robot_figures` those of a robot
maneuver, :mod:`.mounts` the physics comparison per base mount; :mod:`.canvas` holds the shared
figure mechanics. The data come from a planning result (``peakforce-plan --plot``), a service
response (``make demo``) or a simulation (``peakforce-compare --figures``).
"""
