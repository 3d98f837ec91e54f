"""Robot backends: the boundary (:mod:`~teachapp.robot.backend`), the simulated CHIMERA
(:mod:`~teachapp.robot.sim`) and the operators that guide it (:mod:`~teachapp.robot.operator`).
"""
