"""The waypoint program: time-parametrised trajectories through recorded waypoints, their
execution on a robot backend, and URScript export."""
