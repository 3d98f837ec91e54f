"""Kinematics of the mobile manipulator and the singularities of the UR family.

- :mod:`~teachapp.kinematics.arm_models`: the named UR models (DH tables, limits, joint names)
  and custom models from TOML/JSON.
- :mod:`~teachapp.kinematics.dh`: plain numpy DH frames and Jacobians (Plücker and geometric),
  the slow reference forms.
- :mod:`~teachapp.kinematics.mobile_manipulator`: mount, robot description, the pinocchio models
  and :class:`~teachapp.kinematics.mobile_manipulator.ArmKinematics` for the control loop.
- :mod:`~teachapp.kinematics.singularity`: the closed-form det J and its factors (Eq. 4–5).
- :mod:`~teachapp.kinematics.surface`: the shoulder-singularity surface (Figure 1).
- :mod:`~teachapp.kinematics.visual`: the robot as URDF with the UR meshes on our frames.

Conventions: ``docs/CONVENTIONS.md``; derivations and tests: ``docs/kinematics.md``.
"""
