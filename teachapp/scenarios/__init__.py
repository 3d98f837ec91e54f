"""The paper's experiments as scripted demonstrations: definitions, a runner, and the plots.

- :mod:`~teachapp.scenarios.definitions`: straight-pull, straight-push, curved-pull, elbow, wrist.
- :mod:`~teachapp.scenarios.runner`: ``run_scenario(name, guards=..., ...)`` and its summary line.
- :mod:`~teachapp.scenarios.plots`: Figures 5–8 and 10 from a recording (``teachapp plot``).
"""
