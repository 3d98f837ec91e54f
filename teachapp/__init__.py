"""teachapp: teach-by-demonstration for a hand-guided mobile manipulator.

Layout (one concept per subpackage):

- ``kinematics/`` arm models (UR DH tables), forward kinematics, Jacobians, singularity measures
- ``control/``    the hand-guidance controller of the paper (pure step function)
- ``safety/``     input validation, limits and fault handling around the controller
- ``robot/``      robot backends (simulated CHIMERA; the boundary a real UR/MiR backend implements)
- ``scenarios/``  scripted operators and the paper's experiments
- ``recording/``  MCAP demonstrations: write, recover, inspect, export, replay
- ``webapp/``     the browser teaching app (viser)
- ``cli/``        the ``teachapp`` command
"""

__version__ = "0.1.0"
