"""Figures (matplotlib, PNG files): they plot the data they are given and plan nothing.

:mod:`peakforce_ros.viz.figures` draws the paper's figures of a CM plan or of a robot maneuver;
the data come from a planning result (``peakforce-plan --plot``) or from a service response
(``make demo``).
"""
