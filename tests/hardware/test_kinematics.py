"""Panda kinematics in numpy: known poses, Jacobian against finite differences, IK round trips."""

import numpy as np

from racer_real.hardware import kinematics as kin


def test_flange_pose_at_libfranka_ready_pose():
    # libfranka's "ready" pose: flange 0.307 m ahead of the base, 0.59 m up (Franka's docs, no hand offset).
    q = np.array([0, -np.pi / 4, 0, -3 * np.pi / 4, 0, np.pi / 2, np.pi / 4])
    X = kin.flange_pose(q)
    np.testing.assert_allclose(X[:3, 3], [0.3069, 0.0, 0.5903], atol=1e-3)
    np.testing.assert_allclose(X[:3, 2], [0, 0, -1], atol=1e-9)  # flange pointing down


def test_ee_is_flange_with_hand_offset():
    q = kin.PANDA_Q_HOME
    X_F, X_E = kin.flange_pose(q), kin.forward_kinematics(q)
    np.testing.assert_allclose(X_E[:3, 3], X_F[:3, 3] + 0.1034 * X_F[:3, 2], atol=1e-12)
    # -45 deg about the flange's z: the EE x axis is the flange's x rotated by -45 deg.
    c = np.cos(np.radians(-45))
    assert np.isclose(X_F[:3, 0] @ X_E[:3, 0], c)


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(1)
    q = rng.uniform(kin.PANDA_Q_LOWER, kin.PANDA_Q_UPPER)
    J = kin.geometric_jacobian(q)
    eps = 1e-6
    X0 = kin.forward_kinematics(q)
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = eps
        X1 = kin.forward_kinematics(q + dq)
        np.testing.assert_allclose((X1[:3, 3] - X0[:3, 3]) / eps, J[:3, i], atol=1e-5)
        np.testing.assert_allclose(kin.rotation_error(X1[:3, :3], X0[:3, :3]) / eps, J[3:, i], atol=1e-5)


def test_ik_round_trip_and_unreachable():
    rng = np.random.default_rng(2)
    solved = 0
    for _ in range(10):
        q = rng.uniform(kin.PANDA_Q_LOWER + 0.2, kin.PANDA_Q_UPPER - 0.2)
        seed = q + rng.normal(0, 0.15, 7)
        sol = kin.inverse_kinematics(kin.forward_kinematics(q), seed)
        if sol is not None:
            solved += 1
            np.testing.assert_allclose(kin.forward_kinematics(sol)[:3, 3], kin.forward_kinematics(q)[:3, 3], atol=1e-3)
            assert np.all(sol >= kin.PANDA_Q_LOWER) and np.all(sol <= kin.PANDA_Q_UPPER)
    assert solved >= 9
    far = kin.forward_kinematics(kin.PANDA_Q_HOME)
    far[:3, 3] = [1.4, 0.0, 0.3]  # beyond the Panda's ~0.855 m reach
    assert kin.inverse_kinematics(far, kin.PANDA_Q_HOME) is None
