"""The static wrench a mass held at the TCP puts on the force-torque sensor.

A part of mass m held with its centre of gravity at the TCP weighs, in the base frame Σ_B (whose
z is the world's vertical: the floor is flat),

    f_B = (0, 0, −m g),    τ_B (about the sensor origin) = (p_E − p_S) × f_B

and the sensor reads it in Σ_S: f_S = R_BSᵀ f_B, τ_S = R_BSᵀ τ_B. The simulator adds this weight
to what its sensor reads; the control loop subtracts it when a part mass is declared.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from teachapp.kinematics.mobile_manipulator import ArmState

Array = NDArray[np.float64]

STANDARD_GRAVITY_M_S2 = 9.80665  # [m/s²]


def weight_base_n(mass_kg: float) -> Array:
    """The weight of ``mass_kg`` in Σ_B: (0, 0, −m g) [N]."""
    return np.array([0.0, 0.0, -float(mass_kg) * STANDARD_GRAVITY_M_S2])


def payload_wrench_sensor(state: ArmState, mass_kg: float) -> Array:
    """The wrench of a mass held at the TCP in Σ_S, torque about the sensor origin [N, N·m]."""
    f_b = weight_base_n(mass_kg)
    tau_b = np.cross(state.p_ee_base_m - state.p_sensor_base_m, f_b)
    R_bs = state.R_base_sensor
    return np.concatenate([R_bs.T @ f_b, R_bs.T @ tau_b])
