"""A UR e-series arm over RTDE with ur_rtde 1.6.5, optionally on a mobile base.

ur_rtde is pinned exactly: its control script's register numbers change between releases. The
base is any :class:`teachapp.robot.base_drive.MobileBase` (MiR over rosbridge).

- :mod:`.status`: the robot's safety status, robot mode and runtime state → :class:`RobotStatus`.
- :mod:`.wrench`: ``actual_TCP_force`` (Σ_M, at the TCP) → the sensor reading in Σ_S, once.
- :mod:`.setup`: what teachapp expects of the robot (payload, TCP, rates) and the checks.
- :mod:`.backend`: :class:`URBackend`, the :class:`teachapp.robot.backend.RobotBackend`.
- :mod:`.check`: ``robot-check``: receive interface and dashboard only, disturbs nothing.
"""
