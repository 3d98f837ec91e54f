"""Safety and robustness (``docs/safety.md``).

- :mod:`~teachapp.safety.config`: :class:`SafetyConfig`, every limit with its unit;
- :mod:`~teachapp.safety.sensor`: NaN / range / stale checks, bias and dead band;
- :mod:`~teachapp.safety.limits`: direction-keeping speed, acceleration, joint-position and
  singularity keep-out limits of the command;
- :mod:`~teachapp.safety.supervisor`: :class:`SafetySupervisor`, both of the above in the loop;
- :mod:`~teachapp.safety.access`: the control token / PIN of the browser app;
- :mod:`~teachapp.safety.faults`: a fault-injecting backend wrapper for tests and soaks;
- :mod:`~teachapp.safety.workspace`: the workspace the shoulder protection leaves free.

The guards that keep the arm from its singularities are part of the control law
(:mod:`teachapp.control.guards`, :mod:`teachapp.control.barrier`); the closed-loop runs that
show they hold are benchmarks (:mod:`teachapp.bench.holding`, :mod:`teachapp.bench.soak`).
"""
