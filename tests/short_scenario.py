"""A JOG scenario of 0.4 s that the program tests share (about 1.5 s for jog_demo.py with
its plots, 1 s for clearance_report.py, after the imports)."""

SHORT_SCENARIO = """
name = "short"
[robot]
variant = "full"
pipe_radius = 0.203
[controller]
h_star = 0.08
height_weights = 20.0
obstacle_weights = 200.0
[[obstacles]]
l = -0.17
z = 0.30
radius = 0.05
[[script]]
duration = 0.2
xdot = [0.025, 0.0, 0.0, 0.0]
[[script]]
duration = 0.2
xdot = [0.0, 0.03, 0.0, 0.2]
"""
