"""Safety and robustness (``docs/safety.md``).

- :mod:`~teachapp.safety.config`: :class:`SafetyConfig`, every limit with its unit;
- :mod:`~teachapp.safety.sensor`: NaN / range / stale checks, bias and dead band;
- :mod:`~teachapp.safety.limits`: direction-keeping speed, acceleration, joint-position and
  singularity keep-out limits of the command;
- :mod:`~teachapp.safety.supervisor`: :class:`SafetySupervisor`, both of the above in the loop;
- :mod:`~teachapp.safety.barrier`: the barrier guard profile and the shoulder guard on S;
- :mod:`~teachapp.safety.access`: the control token / PIN of the browser app;
- :mod:`~teachapp.safety.faults`: a fault-injecting backend wrapper for tests and soaks;
- :mod:`~teachapp.safety.holding`, :mod:`~teachapp.safety.workspace`,
  :mod:`~teachapp.safety.soak`: the closed-loop guard runs, the workspace measure and the soak
  behind ``teachapp bench safety``.
"""
