"""The hand-guidance controller of the paper (``CONTROL_SPEC.md`` §3), one concept per module.

- :mod:`~teachapp.control.params`: :class:`ControllerParams` (Table 1, validated, TOML) and the
  plain :class:`ControllerGains` the step reads.
- :mod:`~teachapp.control.zones`: UR / Pull / Push mode from r (§3.1).
- :mod:`~teachapp.control.projection`: force to the base, the trailer hitch (Eq. 7, corrected).
- :mod:`~teachapp.control.spring`: virtual springs (Eq. 10).
- :mod:`~teachapp.control.guards`: elbow and wrist guards (Eq. 11–21, corrected), profiles.
- :mod:`~teachapp.control.barrier`: the barrier guard profile and the shoulder guard on S (not
  in the paper).
- :mod:`~teachapp.control.admittance`: admittance, rotation compensation, q̇ (Eq. 6, 8).
- :mod:`~teachapp.control.step`: the pure step ``controller_step(kin, wrench_sensor, gains)``.
"""
