"""lfd.control: the controllers on plain arrays (paper 001, Sec. VI) that the worlds call."""

import numpy as np
import pytest

from lfd.control import (
    as_gain_matrix,
    clip_torque,
    impedance_law,
    joint_torque,
    limit_norm,
    pd_matrix,
    stable_pd_force,
    task_space_torque,
    to_joint_space,
)


def _spd(rng, n, d, scale):
    A = rng.normal(size=(n, d, d))
    return scale * (A @ np.swapaxes(A, 1, 2) + d * np.eye(d))


def test_impedance_law_is_eq_2():
    rng = np.random.default_rng(0)
    Kp, Kv = _spd(rng, 1, 3, 100.0)[0], _spd(rng, 1, 3, 10.0)[0]
    q_des, q, qd_des, qd, u = rng.normal(size=(5, 3))
    assert np.allclose(impedance_law(Kp, Kv, q_des, q, qd_des, qd, u), Kp @ (q_des - q) + Kv @ (qd_des - qd) + u)
    assert np.array_equal(impedance_law(Kp, Kv, q, q, qd, qd, u), u)  # on the plan: only the feed-forward force


def test_stable_pd_is_the_pd_law_at_the_predicted_next_state():
    """F = Kp (q_des - q_next) + Kv (qd_des - qd_next) + u with the next state of a mass under F."""
    rng = np.random.default_rng(1)
    n, dt, m = 2, 1e-3, 6.5
    Kp, Kv = _spd(rng, n, 3, 500.0), _spd(rng, n, 3, 50.0)
    q_des, q, qd_des, qd, u = rng.normal(size=(5, n, 3))
    F = stable_pd_force(Kp, Kv, q_des, q, qd_des, qd, u, dt, m)
    pd = F - u
    qd_next = qd + dt * pd / m  # the PD part accelerates the mass; u is applied as given
    q_next = q + dt * qd
    expect = np.einsum("nij,nj->ni", Kp, q_des - q_next) + np.einsum("nij,nj->ni", Kv, qd_des - qd_next)
    assert np.allclose(pd, expect)
    # with no damping it is the plain PD at the predicted position
    Z = np.zeros_like(Kv)
    assert np.allclose(
        stable_pd_force(Kp, Z, q_des, q, qd_des, qd, u, dt, m), np.einsum("nij,nj->ni", Kp, q_des - q - dt * qd) + u
    )


def test_force_and_torque_limits():
    F, over = limit_norm(np.array([[30.0, 40.0, 0.0], [1.0, 0.0, 0.0]]), 10.0)
    assert over.tolist() == [True, False]
    assert np.allclose(F, [[6.0, 8.0, 0.0], [1.0, 0.0, 0.0]])
    tau, clipped = clip_torque(np.array([100.0, -5.0, -20.0]), np.array([87.0, 87.0, 12.0]))
    assert clipped and tau.tolist() == [87.0, -5.0, -12.0]
    tau, clipped = clip_torque(np.array([1.0, -1.0]), 2.0)
    assert not clipped and tau.tolist() == [1.0, -1.0]


def test_joint_space_gains_map_task_stiffness_through_the_jacobian():
    rng = np.random.default_rng(2)
    T, d, nj = 4, 3, 7
    Kp, Kv = _spd(rng, T, d, 100.0), _spd(rng, T, d, 10.0)
    J = rng.normal(size=(T, d, nj))
    Kpt, Kvt = to_joint_space(Kp, Kv, J, 0.5, np.full(nj, 0.1))
    dtheta = rng.normal(size=nj)
    # the joint stiffness acting on a small joint displacement is the task stiffness on J dtheta (+ PD)
    assert np.allclose(Kpt[1] @ dtheta, J[1].T @ Kp[1] @ J[1] @ dtheta + 0.5 * dtheta)
    assert np.allclose(Kvt - np.swapaxes(J, 1, 2) @ Kv @ J, 0.1 * np.eye(nj))
    with pytest.raises(ValueError, match="jacobians must have shape"):
        to_joint_space(Kp, Kv, J[:, :2], 0.5, 0.1)
    with pytest.raises(ValueError, match="kp_pd must have non-negative"):
        to_joint_space(Kp, Kv, J, -np.ones(nj), 0.1)


def test_the_plan_form_of_to_joint_space_gives_the_same_numbers():
    from lfd.impedance import ImpedancePlan
    from lfd.impedance import to_joint_space as plan_to_joint_space

    rng = np.random.default_rng(3)
    T = 5
    Kp, Kv = _spd(rng, T, 3, 100.0), _spd(rng, T, 3, 10.0)
    J = rng.normal(size=(T, 3, 7))
    z = np.zeros((T, 3))
    plan = ImpedancePlan(
        t=np.arange(T) * 0.1,
        q_mean=z,
        qd_mean=z,
        u_mean=z,
        Kp=Kp,
        Kv=Kv,
        Kp_raw=Kp,
        Kv_raw=Kv,
        cov=np.zeros((T, 3, 3, 3)),
    )
    a, b = plan_to_joint_space(plan, J, 1.0, 0.2)
    c, d = to_joint_space(Kp, Kv, J, 1.0, 0.2)
    assert np.array_equal(a, c) and np.array_equal(b, d)


def test_null_space_posture_torque_exerts_no_end_effector_wrench():
    rng = np.random.default_rng(4)
    J = rng.normal(size=(6, 7))
    q, q0 = rng.normal(size=(2, 7))
    tau = task_space_torque(J, np.zeros(3), np.zeros(3), q, q0, 5.0)
    # the posture term lies in the null space of J^T's range: it does no work on the hand
    assert np.allclose(np.linalg.pinv(J.T) @ tau, 0.0, atol=1e-9)
    f, m = rng.normal(size=(2, 3))
    assert np.allclose(task_space_torque(J, f, m, q, q, 5.0), J[:3].T @ f + J[3:].T @ m)


def test_joint_torque_law_and_gain_helpers():
    rng = np.random.default_rng(5)
    th, thd, th_ref, thd_ref = rng.normal(size=(4, 7))
    Kp, Kv = _spd(rng, 1, 7, 10.0)[0], _spd(rng, 1, 7, 1.0)[0]
    J, u = rng.normal(size=(3, 7)), rng.normal(size=3)
    tau = joint_torque(th, thd, theta_ref=th_ref, thetad_ref=thd_ref, kp_theta=Kp, kv_theta=Kv, jacobian=J, u_ref=u)
    assert np.allclose(tau, Kp @ (th_ref - th) + Kv @ (thd_ref - thd) + J.T @ u)
    assert as_gain_matrix(2.0, 2, 3).shape == (2, 3, 3) and as_gain_matrix([1, 2, 3], 1, 3, T=4).shape == (4, 1, 3, 3)
    assert np.array_equal(pd_matrix([1.0, 2.0], 2, "k"), np.diag([1.0, 2.0]))


def test_pfactor_is_the_smallest_translational_stiffness_over_the_reference():
    from lfd.control import pfactor

    # the authors store gains negative and take max(diag(Kp)) / -100: the smallest magnitude
    assert pfactor(np.diag([50.0, 200.0, 300.0]), 100.0) == pytest.approx(0.5)
    assert pfactor(-np.diag([50.0, 200.0, 300.0]), 100.0) == pytest.approx(0.5)
    assert pfactor(np.diag([0.0, 200.0, 300.0]), 100.0) == 0.0  # compliant along one axis: no default PD
    assert pfactor(np.diag([150.0, 200.0, 300.0]), 100.0) == 1.0  # stiff along every axis: clipped at 1
    full = np.array([[80.0, 30.0, 0.0], [30.0, 120.0, 5.0], [0.0, 5.0, 400.0]])  # only the diagonal is read
    assert pfactor(full, 100.0) == pytest.approx(0.8)


def test_pfactor_broadcasts_over_time_steps_and_arms():
    from lfd.control import pfactor

    T, n = 7, 2
    k = np.linspace(0.0, 250.0, T * n * 3).reshape(T, n, 3)
    Kp = k[..., None] * np.eye(3)
    pf = pfactor(Kp, 100.0)
    assert pf.shape == (T, n)
    np.testing.assert_allclose(pf, np.clip(k.min(axis=-1) / 100.0, 0.0, 1.0))


@pytest.mark.parametrize(
    "Kp,ref,match",
    [
        (np.eye(2), 100.0, r"shape \(\.\.\., 3, 3\)"),
        (np.ones(3), 100.0, r"shape \(\.\.\., 3, 3\)"),
        (np.full((3, 3), np.nan), 100.0, "NaN"),
        (np.eye(3), 0.0, "ref_N_m"),
        (np.eye(3), float("inf"), "ref_N_m"),
    ],
)
def test_pfactor_rejects_bad_input(Kp, ref, match):
    from lfd.control import pfactor

    with pytest.raises(ValueError, match=match):
        pfactor(Kp, ref)
