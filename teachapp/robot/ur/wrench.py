"""The UR's wrench as the controller's sensor reading, converted once at the boundary.

``actual_TCP_force`` is the wrench on the tool at the TCP, expressed in UR's base frame Σ_M
(= ``arm_base``, ``docs/CONVENTIONS.md``), compensated by the robot with *its* payload and TCP.
The controller expects the sensor reading: the same wrench in Σ_S about the sensor origin::

    f_B = R_BM f_M,             τ_B = R_BM τ_M                 (τ about the TCP p_E)
    f_S = R_BSᵀ f_B,            τ_S = R_BSᵀ (τ_B + (p_E − p_S) × f_B)

(the inverse of the controller's ``f_B = R_BS f_S``, ``τ_E = R_BS τ_S + (p_S − p_E) × f_B``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from teachapp.kinematics.mobile_manipulator import ArmState

Array = NDArray[np.float64]


def wrench_sensor_from_tcp_force(tcp_force_arm: Array, kin: ArmState, R_base_arm: Array) -> Array:
    """Σ_S reading [N, N·m] (torque about the sensor origin) of ``actual_TCP_force`` (Σ_M, at
    the TCP) at the configuration of ``kin``; ``R_base_arm`` is Σ_M in Σ_B (the mount)."""
    w = np.asarray(tcp_force_arm, dtype=float).reshape(6)
    f_base = R_base_arm @ w[:3]
    tau_tcp_base = R_base_arm @ w[3:]
    r_sensor_tcp = kin.p_ee_base_m - kin.p_sensor_base_m  # p_E − p_S in Σ_B [m]
    R_bs = kin.R_base_sensor
    f_sensor = R_bs.T @ f_base
    tau_sensor = R_bs.T @ (tau_tcp_base + np.cross(r_sensor_tcp, f_base))
    return np.concatenate([f_sensor, tau_sensor])
