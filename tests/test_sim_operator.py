"""Operator models: the wrench-profile hand and the spring hand."""

from __future__ import annotations

import threading

import numpy as np
import pinocchio as pin
import pytest

from teachapp.errors import InvalidInputError
from teachapp.robot.operator import SpringHand, WrenchProfileHand, linear_path

P = np.zeros(3)
R = np.eye(3)


def test_profile_ramps_holds_and_releases() -> None:
    """0 before start, linear ramp, full hold, linear release, 0 after."""
    w = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    hand = WrenchProfileHand(w, start_s=1.0, ramp_s=0.5, hold_s=2.0, release_s=0.2)
    np.testing.assert_array_equal(hand.wrench_world(0.5, P, R), np.zeros(6))
    np.testing.assert_allclose(hand.wrench_world(1.25, P, R), 0.5 * w)
    np.testing.assert_allclose(hand.wrench_world(2.0, P, R), w)
    assert hand.hold_end_s == pytest.approx(3.5) and hand.released_s == pytest.approx(3.7)
    np.testing.assert_allclose(hand.wrench_world(3.6, P, R), 0.5 * w)
    np.testing.assert_array_equal(hand.wrench_world(4.0, P, R), np.zeros(6))


def test_spring_hand_force_is_stiffness_times_offset_capped() -> None:
    """f = k (target − p), scaled down to f_max when longer."""
    hand = SpringHand(stiffness_n_m=100.0, force_max_n=20.0)
    hand.set_target(np.array([0.1, 0.0, 0.0]))
    np.testing.assert_allclose(hand.wrench_world(0.0, P, R)[:3], [10.0, 0.0, 0.0])
    hand.set_target(np.array([0.3, 0.4, 0.0]))  # 50 N uncapped along (0.6, 0.8)
    np.testing.assert_allclose(hand.wrench_world(0.0, P, R)[:3], [12.0, 16.0, 0.0])
    np.testing.assert_array_equal(hand.wrench_world(0.0, P, R)[3:], np.zeros(3))


def test_spring_hand_torque_rotates_toward_the_target_orientation() -> None:
    """τ = k_rot · log(R_target R_tcpᵀ): about the axis that turns the TCP to the target."""
    hand = SpringHand(stiffness_rot_nm_rad=2.0, torque_max_nm=10.0)
    axis = np.array([0.0, 0.6, 0.8])
    target = pin.exp3(axis * 0.3)
    quat = pin.Quaternion(target)
    hand.set_target(P, quat_world_xyzw=np.array([quat.x, quat.y, quat.z, quat.w]))
    np.testing.assert_allclose(hand.wrench_world(0.0, P, R)[3:], 2.0 * 0.3 * axis, atol=1e-12)


def test_release_means_no_wrench_and_set_target_resumes() -> None:
    """After release() the hand applies nothing until a new target."""
    hand = SpringHand()
    hand.set_target(np.array([0.1, 0.0, 0.0]))
    hand.release()
    assert not hand.holding
    np.testing.assert_array_equal(hand.wrench_world(0.0, P, R), np.zeros(6))
    hand.set_target(np.array([0.0, 0.0, 0.1]))
    assert hand.holding and hand.wrench_world(0.0, P, R)[2] > 0.0


def test_scripted_path_moves_the_target_then_releases() -> None:
    """linear_path: start, constant velocity, hold, then None (released)."""
    path = linear_path(np.zeros(3), np.array([0.2, 0.0, 0.0]), start_s=1.0, move_s=2.0, hold_s=1.0)
    hand = SpringHand(stiffness_n_m=10.0, force_max_n=100.0)
    hand.follow(path)
    np.testing.assert_allclose(hand.wrench_world(0.5, P, R)[:3], 0.0)
    np.testing.assert_allclose(hand.wrench_world(2.0, P, R)[:3], [10.0 * 0.2, 0.0, 0.0])
    np.testing.assert_allclose(hand.wrench_world(3.5, P, R)[:3], [10.0 * 0.4, 0.0, 0.0])
    np.testing.assert_array_equal(hand.wrench_world(4.5, P, R), np.zeros(6))


def test_targets_may_be_set_from_another_thread() -> None:
    """Concurrent set_target/release and wrench reads never raise and give consistent wrenches."""
    hand = SpringHand(stiffness_n_m=1.0, force_max_n=10.0)
    stop = threading.Event()

    def writer() -> None:
        k = 0
        while not stop.is_set():
            hand.set_target(np.array([0.1 * (k % 2), 0.0, 0.0]))
            hand.release()
            k += 1

    thread = threading.Thread(target=writer)
    thread.start()
    try:
        for _ in range(2000):
            fx = hand.wrench_world(0.0, P, R)[0]
            assert fx in (0.0, pytest.approx(0.1))
    finally:
        stop.set()
        thread.join()


def test_invalid_hands_are_rejected() -> None:
    """NaN wrenches, negative times and zero quaternions are invalid input."""
    with pytest.raises(InvalidInputError):
        WrenchProfileHand(np.array([np.nan, 0, 0, 0, 0, 0]))
    with pytest.raises(InvalidInputError):
        WrenchProfileHand(np.zeros(6), hold_s=-1.0)
    with pytest.raises(InvalidInputError):
        SpringHand().set_target(P, quat_world_xyzw=np.zeros(4))
