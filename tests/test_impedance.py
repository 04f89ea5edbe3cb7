"""Tests of lfd.impedance (paper 001, Sec. V-B, VI) against independent facts.

The synthetic demonstrations follow the paper's generative model, eq. (2):
u = Kp(t)(q̄ - q) + Kv(t)(q̄d - qd) + ū + noise, with known, time-varying gains.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfd.control.laws import joint_torque
from lfd.impedance import ImpedancePlan, fit_gains, fit_variable_impedance, to_joint_space, windowed_covariance

WEAK = dict(wp=1e-6, wv=1e-6)  # a prior too weak to matter against the data


def diag(K):
    """(T, d, d) -> (T, d) diagonal gains."""
    return np.diagonal(K, axis1=1, axis2=2)


def linear_gaussian_demos(seed, D, t, Kp, Kv, sq, sv, noise=0.05, d=3):
    """Demos of the law of eq. (2) with deviations independent of each other.

    Kp, Kv, sq, sv : arrays (T,) -- gains and std of position / velocity deviations.
    """
    rng = np.random.default_rng(seed)
    T = t.size
    qbar = np.stack([0.3 * np.sin(0.5 * t + k) for k in range(d)], axis=1)
    qdbar = np.gradient(qbar, t, axis=0)
    ubar = np.stack([2.0 + np.cos(0.3 * t + k) for k in range(d)], axis=1)
    dq = sq[None, :, None] * rng.standard_normal((D, T, d))
    dv = sv[None, :, None] * rng.standard_normal((D, T, d))
    u = ubar - Kp[None, :, None] * dq - Kv[None, :, None] * dv + noise * rng.standard_normal((D, T, d))
    return qbar + dq, qdbar + dv, u


def two_phase(t, t_switch, stiff, compliant):
    return np.where(t < t_switch, stiff, compliant).astype(float)


# ---------------------------------------------------------------------------
# recovery of known gains
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def two_phase_demos():
    t = np.linspace(0.0, 20.0, 201)
    Kp = two_phase(t, 10.0, 300.0, 20.0)  # stiff then compliant
    Kv = two_phase(t, 10.0, 25.0, 5.0)
    sq = two_phase(t, 10.0, 0.01, 0.05)  # compliant => positions vary more
    sv = two_phase(t, 10.0, 0.1, 0.2)
    q, qd, u = linear_gaussian_demos(1, 100, t, Kp, Kv, sq, sv)
    return t, q, qd, u, Kp, Kv


@pytest.mark.parametrize(
    "options",
    [dict(), dict(joint=True), dict(per_dof=False), dict(per_dof=False, joint=True, constraint="nnls")],
    ids=["paper", "joint", "full", "full-joint-nnls"],
)
def test_recovers_time_varying_gains_within_10_percent(two_phase_demos, options):
    t, q, qd, u, Kp, Kv = two_phase_demos
    plan = fit_gains(q, qd, u, t, sigma=1.0, **WEAK, **options)
    # judge away from the switch (>= 4 sigma) where the window mixes the phases
    for phase in (np.flatnonzero((t >= 1) & (t <= 6)), np.flatnonzero((t >= 14) & (t <= 19))):
        np.testing.assert_allclose(diag(plan.Kp)[phase], Kp[phase, None] * np.ones(3), rtol=0.10)
        np.testing.assert_allclose(diag(plan.Kv)[phase], Kv[phase, None] * np.ones(3), rtol=0.10)
    # means need no window: they are the per-step averages
    np.testing.assert_allclose(plan.q_mean, q.mean(axis=0))
    np.testing.assert_allclose(plan.qd_mean, qd.mean(axis=0))
    np.testing.assert_allclose(plan.u_mean, u.mean(axis=0))
    if options.get("per_dof", True):
        off = plan.Kp - np.einsum("tk,kl->tkl", diag(plan.Kp), np.eye(3))
        assert np.all(off == 0.0)


def test_full_covariance_learns_rotated_stiffness():
    """Stiffness along a non-axis-aligned direction needs full covariances."""
    t = np.linspace(0.0, 10.0, 101)
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    R = np.array([[c, -s], [s, c]])
    K = R @ np.diag([300.0, 20.0]) @ R.T  # [[160, 140], [140, 160]]
    rng = np.random.default_rng(3)
    D, T = 80, t.size
    dq = 0.02 * rng.standard_normal((D, T, 2))
    dv = 0.1 * rng.standard_normal((D, T, 2))
    u = 1.0 - dq @ K.T - dv @ (10.0 * np.eye(2)).T + 0.05 * rng.standard_normal((D, T, 2))
    full = fit_gains(dq, dv, u, t, per_dof=False, **WEAK)
    mid = slice(20, 81)
    err = np.linalg.norm(full.Kp[mid] - K, axis=(1, 2)) / np.linalg.norm(K)
    assert err.max() < 0.10
    # per DOF sees only the diagonal (deviations are independent across axes)
    per = fit_gains(dq, dv, u, t, **WEAK)
    np.testing.assert_allclose(diag(per.Kp)[mid], np.full((61, 2), 160.0), rtol=0.10)
    assert np.all(per.Kp[:, 0, 1] == 0.0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), shift=st.floats(-5.0, 5.0), per_dof=st.booleans(), joint=st.booleans())
def test_gains_invariant_to_offsets_time_shift_and_demo_order(seed, shift, per_dof, joint):
    """Gains depend on deviations only: adding constants to q, qd, u, shifting
    time or reordering the demos leaves them unchanged."""
    rng = np.random.default_rng(seed)
    D, T, d = 4, 12, 2
    q, qd, u = (rng.standard_normal((D, T, d)) for _ in range(3))
    t = np.cumsum(rng.uniform(0.05, 0.5, T))
    base = fit_gains(q, qd, u, t, sigma=0.7, per_dof=per_dof, joint=joint)
    perm = rng.permutation(D)
    moved = fit_gains(
        q[perm] + shift, qd[perm] - shift, u[perm] + 2 * shift, t + shift, sigma=0.7, per_dof=per_dof, joint=joint
    )
    np.testing.assert_allclose(moved.Kp, base.Kp, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(moved.Kv, base.Kv, rtol=1e-6, atol=1e-6)
    if per_dof:
        assert np.all(base.Kp >= 0.0) and np.all(base.Kv >= 0.0)
    else:  # clipping = projection of the symmetric part onto the PSD cone
        assert np.linalg.eigvalsh(base.Kp).min() > -1e-9


# ---------------------------------------------------------------------------
# the prior
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("per_dof", [True, False])
@pytest.mark.parametrize("joint", [False, True])
@pytest.mark.parametrize("constraint", ["clip", "nnls", "none"])
def test_identical_demos_give_prior_gains(per_dof, joint, constraint):
    """Identical demos: every deviation from its step's mean is 0, so Σ̂_t = 0 and
    Σ_t = Ψ / (ν + D + P + 1); the factor cancels in the conditional, leaving
    Kp = -Ψ_uq Ψ_qq^-1 = -(-K0p Ψ_qq) Ψ_qq^-1 = K0p I (likewise Kv = K0v I), for
    any trajectory and any window."""
    t = np.linspace(0.0, 5.0, 51)
    rng = np.random.default_rng(0)
    one_q = np.cumsum(rng.standard_normal((51, 3)), axis=0) * 0.01
    one_u = rng.standard_normal((51, 3))
    q = np.repeat(one_q[None], 4, axis=0)
    qd = np.repeat(np.gradient(one_q, t, axis=0)[None], 4, axis=0)
    u = np.repeat(one_u[None], 4, axis=0)
    plan = fit_gains(q, qd, u, t, per_dof=per_dof, joint=joint, constraint=constraint)
    np.testing.assert_allclose(plan.Kp, np.broadcast_to(100.0 * np.eye(3), plan.Kp.shape), atol=1e-6)
    np.testing.assert_allclose(plan.Kv, np.broadcast_to(20.0 * np.eye(3), plan.Kv.shape), atol=1e-6)
    plan = fit_gains(q, qd, u, t, K0p=[50.0, 70.0, 90.0], K0v=7.0, per_dof=per_dof, joint=joint)
    np.testing.assert_allclose(diag(plan.Kp), np.tile([50.0, 70.0, 90.0], (51, 1)), rtol=1e-8)
    np.testing.assert_allclose(diag(plan.Kv), np.full((51, 3), 7.0), rtol=1e-8)


def test_identical_demos_with_a_motionless_axis_still_give_prior():
    """A DOF that never moves has Var(Q) = 0; the tiny ridge keeps K = K0p."""
    t = np.linspace(0.0, 1.0, 11)
    q = np.zeros((3, 11, 2))
    q[:, :, 0] = t
    qd = np.gradient(q, t, axis=1)
    plan = fit_gains(q, qd, np.ones((3, 11, 2)), t)
    np.testing.assert_allclose(diag(plan.Kp), np.full((11, 2), 100.0), rtol=1e-8)
    np.testing.assert_allclose(diag(plan.Kv), np.full((11, 2), 20.0), rtol=1e-8)


def test_map_estimate_by_hand():
    """Two demos, one step, one DOF, worked on paper.

    q = (0, 2): mean 1, deviations (-1, 1), Σ̂_qq = 1 (population), Var(Q) = 1.
    qd = (1, 3): Σ̂_vv = 1, Var(Qd) = 1.  u = (5, 1): deviations (2, -2),
    Σ̂_uq = Σ̂_uv = -2.  With D = 2, wp = 0.1, K0p = 100, wv = 10, K0v = 20:
    Kp = (2*2 + 100*0.1) / (2*1 + 0.1) = 14/2.1,  Kv = (2*2 + 20*10)/(2 + 10) = 17,
    and with P = 3, ν = 5: Σ_qq = (2*1 + 0.1) / (5 + 2 + 3 + 1) = 2.1/11.
    """
    q = np.array([0.0, 2.0]).reshape(2, 1, 1)
    qd = np.array([1.0, 3.0]).reshape(2, 1, 1)
    u = np.array([5.0, 1.0]).reshape(2, 1, 1)
    plan = fit_gains(q, qd, u, [0.0])
    assert plan.Kp[0, 0, 0] == pytest.approx(14.0 / 2.1, rel=1e-7)
    assert plan.Kv[0, 0, 0] == pytest.approx(17.0, rel=1e-7)
    assert plan.cov[0, 0, 0, 0] == pytest.approx(2.1 / 11.0, rel=1e-7)
    assert plan.cov[0, 0, 2, 0] == pytest.approx((2 * -2.0 - 100.0 * 0.1) / 11.0, rel=1e-7)
    assert plan.nu == 5.0
    # ν only rescales Σ_t: the gains do not change
    other = fit_gains(q, qd, u, [0.0], nu=50.0)
    assert other.Kp[0, 0, 0] == pytest.approx(plan.Kp[0, 0, 0], rel=1e-12)
    assert other.cov[0, 0, 0, 0] == pytest.approx(2.1 / (50 + 2 + 3 + 1), rel=1e-7)


def test_window_weights_normalised_over_samples():
    """Two steps, σ huge: both steps weigh 1/2, so Σ̂ is the average of the
    per-step covariances; σ tiny: each step keeps its own."""
    q = np.array([[0.0, 0.0], [2.0, 6.0]]).reshape(2, 2, 1)  # per-step Σ̂_qq 1 and 9
    qd = np.array([[1.0, 1.0], [3.0, 3.0]]).reshape(2, 2, 1)
    u = np.array([[5.0, 0.0], [1.0, 0.0]]).reshape(2, 2, 1)  # Σ̂_uq -2 and 0
    t = [0.0, 1.0]
    wp = 1e-9
    wide = fit_gains(q, qd, u, t, sigma=1e6, wp=wp, constraint="none")
    # pooled Σ̂_qq = 5, Σ̂_uq = -1 => K ≈ 1/5 at both steps
    np.testing.assert_allclose(diag(wide.Kp_raw)[:, 0], [0.2, 0.2], rtol=1e-5)
    narrow = fit_gains(q, qd, u, t, sigma=1e-3, wp=wp, constraint="none")
    np.testing.assert_allclose(diag(narrow.Kp_raw)[:, 0], [2.0, 0.0], atol=1e-5)
    # direct check of the helper
    m = np.array([[1.0], [9.0]])
    np.testing.assert_allclose(
        windowed_covariance(np.array(t), m, 1.0),
        [[(1 + 9 * np.exp(-0.5)) / (1 + np.exp(-0.5))], [(9 + np.exp(-0.5)) / (1 + np.exp(-0.5))]],
    )


def test_weak_and_strong_prior_interpolate():
    """Raw per-DOF gain = (D Σ̂_qq K̂ + Ψ_qq K0p)/(D Σ̂_qq + Ψ_qq): the strong
    prior drives the gains to K0p, the weak one to the data."""
    t = np.linspace(0.0, 10.0, 51)
    q, qd, u = linear_gaussian_demos(
        5, 20, t, np.full(51, 300.0), np.full(51, 5.0), np.full(51, 0.01), np.full(51, 0.1)
    )
    strong = fit_gains(q, qd, u, t, wp=1e6, wv=1e6)
    np.testing.assert_allclose(diag(strong.Kp), 100.0, rtol=1e-3)
    np.testing.assert_allclose(diag(strong.Kv), 20.0, rtol=1e-3)
    weak = fit_gains(q, qd, u, t, **WEAK)
    assert np.all(np.abs(diag(weak.Kp) - 300.0) < 30.0)


# ---------------------------------------------------------------------------
# divergence after a grasp: negative raw gains are clipped to zero
# ---------------------------------------------------------------------------


def diverging_demos(seed=2, D=8):
    """Tight grasp (t < 5 s, stiff law), then the demos pull away in different
    directions; the harder a demo pulls, the further it goes, so force and
    deviation correlate positively and the raw gain is negative (Sec. VI-A)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 15.0, 151)
    T = t.size
    after = np.clip(t - 5.0, 0.0, None)
    direction = rng.standard_normal((D, 1, 3))
    dq = 0.002 * rng.standard_normal((D, T, 3)) + 0.05 * direction * after[None, :, None]
    dv = 0.01 * rng.standard_normal((D, T, 3)) + 0.05 * direction * (t >= 5.0)[None, :, None]
    grip = t < 5.0
    pull = 40.0 * dq  # pulling force along the deviation
    stiff = -200.0 * dq - 10.0 * dv
    u = 3.0 + np.where(grip[None, :, None], stiff, pull) + 0.02 * rng.standard_normal((D, T, 3))
    return t, dq, dv, u


@pytest.mark.parametrize("constraint", ["clip", "nnls"])
def test_diverging_demos_give_zero_not_negative_gains(constraint):
    t, q, qd, u = diverging_demos()
    plan = fit_gains(q, qd, u, t, constraint=constraint, **WEAK)
    late = t >= 9.0
    assert np.all(diag(plan.Kp_raw)[late] < 0.0)  # the scenario does make them negative
    assert np.all(diag(plan.Kp)[late] == 0.0)
    assert np.all(plan.Kp >= 0.0) and np.all(plan.Kv >= 0.0)
    early = t <= 2.0
    assert np.all(diag(plan.Kp)[early] > 100.0)
    # with the paper's prior, gains stay positive longer but are never negative
    paper = fit_gains(q, qd, u, t)
    assert np.all(paper.Kp >= 0.0)


def test_full_covariance_clip_projects_onto_psd():
    t, q, qd, u = diverging_demos()
    plan = fit_gains(q, qd, u, t, per_dof=False, **WEAK)
    for K in (plan.Kp, plan.Kv):
        np.testing.assert_allclose(K, np.swapaxes(K, 1, 2), atol=1e-9)
        assert np.linalg.eigvalsh(K).min() > -1e-8
    raw = fit_gains(q, qd, u, t, per_dof=False, constraint="none", **WEAK)
    assert np.linalg.eigvalsh(0.5 * (raw.Kp + np.swapaxes(raw.Kp, 1, 2)))[t >= 9].max() < 0
    assert np.allclose(plan.Kp[t >= 9], 0.0, atol=1e-8)


def test_nnls_joint_conditioning_resolves_with_active_constraint():
    """Joint conditioning on (q, qd) with NNLS: where Kp would be negative the
    constrained optimum sets Kp = 0 and re-fits Kv on qd alone, i.e.
    Kv = -Σ_uv / Σ_vv, which differs from clipping the joint solution."""
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 4.0, 41)
    D, T = 40, t.size
    dv = 0.1 * rng.standard_normal((D, T, 1))
    dq = 0.5 * 0.1 * dv + 0.003 * rng.standard_normal((D, T, 1))  # correlated
    u = 30.0 * dq - 10.0 * dv + 0.01 * rng.standard_normal((D, T, 1))  # negative Kp
    clip = fit_gains(dq, dv, u, t, joint=True, **WEAK)
    nn = fit_gains(dq, dv, u, t, joint=True, constraint="nnls", **WEAK)
    assert np.all(clip.Kp_raw < 0) and np.all(nn.Kp == 0.0) and np.all(clip.Kp == 0.0)
    c = nn.cov[:, 0]  # (T, 3, 3) ordered (q, qd, u)
    np.testing.assert_allclose(nn.Kv[:, 0, 0], -c[:, 2, 1] / c[:, 1, 1], rtol=1e-6)
    assert np.all(np.abs(nn.Kv[:, 0, 0] - clip.Kv[:, 0, 0]) > 0.1)
    # for separate conditioning per DOF, NNLS is the same as clipping
    t2, q2, qd2, u2 = diverging_demos()
    a = fit_gains(q2, qd2, u2, t2, constraint="nnls", **WEAK)
    b = fit_gains(q2, qd2, u2, t2, constraint="clip", **WEAK)
    np.testing.assert_allclose(a.Kp, b.Kp, atol=1e-8)
    np.testing.assert_allclose(a.Kv, b.Kv, atol=1e-8)


# ---------------------------------------------------------------------------
# temporal window
# ---------------------------------------------------------------------------


def total_variation(plan):
    return float(np.abs(np.diff(diag(plan.Kp), axis=0)).sum())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_window_makes_gains_smoother_as_sigma_grows(seed):
    t = np.linspace(0.0, 20.0, 201)
    Kp = 100.0 + 60.0 * np.sin(0.3 * t)  # slowly varying truth
    q, qd, u = linear_gaussian_demos(
        seed, 5, t, Kp, np.full(201, 10.0), np.full(201, 0.01), np.full(201, 0.05), noise=0.5
    )
    sigmas = [0.05, 0.2, 0.5, 1.0, 3.0]
    tv = [total_variation(fit_gains(q, qd, u, t, sigma=s)) for s in sigmas]
    assert all(a > b for a, b in zip(tv, tv[1:])), tv
    # a window much wider than the trajectory pools every step equally: constant gains
    flat = fit_gains(q, qd, u, t, sigma=1e6)
    assert total_variation(flat) < 1e-6 * tv[0]


# ---------------------------------------------------------------------------
# velocities by finite differences (Sec. V-B)
# ---------------------------------------------------------------------------


def test_fit_variable_impedance_uses_finite_differences():
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0.0, 5.0, 40))  # non-uniform times
    a = rng.standard_normal((6, 1, 3))
    b = rng.standard_normal((6, 1, 3))
    q = a + b * t[None, :, None]  # straight lines: exact velocity b
    u = rng.standard_normal((6, 40, 3))
    qd = np.broadcast_to(b, q.shape)
    expected = fit_gains(q, qd, u, t)
    for demos in (
        {"q": q, "u": u, "t": t},
        {"x_m": q, "f_N": u, "t_s": np.tile(t, (6, 1))},
        [{"q": q[i], "u": u[i], "t": t} for i in range(6)],
    ):
        plan = fit_variable_impedance(demos)
        np.testing.assert_allclose(plan.qd_mean, expected.qd_mean, atol=1e-9)
        np.testing.assert_allclose(plan.Kp, expected.Kp, rtol=1e-6)
        np.testing.assert_allclose(plan.Kv, expected.Kv, rtol=1e-6)

    class Aligned:  # attribute access
        positions, forces = q, u

    plan = fit_variable_impedance(Aligned(), t=t, sigma=0.5)
    assert plan.sigma == 0.5 and plan.Kp.shape == (40, 3, 3)


def test_fit_variable_impedance_accepts_lfd_demos():
    from lfd.data import Demo

    t = np.linspace(0.0, 1.0, 20)
    rng = np.random.default_rng(0)
    demos = [
        Demo(
            kind="sculpt", channels={"t_s": t, "x_m": rng.standard_normal((20, 2)), "f_N": rng.standard_normal((20, 2))}
        )
        for _ in range(3)
    ]
    plan = fit_variable_impedance(demos)
    assert plan.Kp.shape == (20, 2, 2) and plan.n_demos == 3


@pytest.mark.parametrize(
    "demos, match",
    [
        ({"u": np.zeros((3, 5, 2)), "t": np.arange(5.0)}, "poses"),
        ({"q": np.zeros((3, 5, 2)), "t": np.arange(5.0)}, "forces"),
        ({"q": np.zeros((3, 5, 2)), "u": np.zeros((3, 5, 2))}, "times"),
        ({"q": np.zeros((3, 1, 2)), "u": np.zeros((3, 1, 2)), "t": [0.0]}, "2 time steps"),
        ([{"q": np.zeros((5, 2)), "u": np.zeros((5, 2)), "t": np.arange(5.0)}], "at least 2"),
        ({"q": np.zeros((3, 5, 2)), "u": np.zeros((3, 5, 2)), "t": np.arange(15.0).reshape(3, 5)}, "shared"),
        (
            [
                {"q": np.zeros((5, 2)), "u": np.zeros((5, 2)), "t": np.arange(5.0)},
                {"q": np.zeros((6, 2)), "u": np.zeros((6, 2)), "t": np.arange(6.0)},
            ],
            "different lengths",
        ),
    ],
)
def test_fit_variable_impedance_bad_input(demos, match):
    with pytest.raises(ValueError, match=match):
        fit_variable_impedance(demos)


# ---------------------------------------------------------------------------
# joint space (Sec. VI-D), 2-link planar arm
# ---------------------------------------------------------------------------


def planar_fk(theta, l1=1.0, l2=1.0):
    t1, t2 = theta
    return np.array([l1 * np.cos(t1) + l2 * np.cos(t1 + t2), l1 * np.sin(t1) + l2 * np.sin(t1 + t2)])


def planar_jacobian(theta, l1=1.0, l2=1.0):
    t1, t2 = theta
    s1, c1, s12, c12 = np.sin(t1), np.cos(t1), np.sin(t1 + t2), np.cos(t1 + t2)
    return np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])


def constant_plan(Kp, Kv, T=2, d=2, u=None):
    z = np.zeros((T, d))
    return ImpedancePlan(
        t=np.arange(float(T)),
        q_mean=z,
        qd_mean=z,
        u_mean=z if u is None else u,
        Kp=np.broadcast_to(Kp, (T, d, d)).copy(),
        Kv=np.broadcast_to(Kv, (T, d, d)).copy(),
        Kp_raw=np.broadcast_to(Kp, (T, d, d)).copy(),
        Kv_raw=np.broadcast_to(Kv, (T, d, d)).copy(),
        cov=np.zeros((T, d, 3, 3)),
    )


def test_to_joint_space_two_link_by_hand():
    """θ = (0, π/2), l1 = l2 = 1: J = [[-1, -1], [1, 0]].
    Kp = diag(100, 50): Jᵀ Kp J = [[150, 100], [100, 100]]; + 1 I.
    Kv = diag(20, 10):  Jᵀ Kv J = [[30, 20], [20, 20]]; + 0.2 I."""
    theta = np.array([0.0, np.pi / 2])
    J = planar_jacobian(theta)
    np.testing.assert_allclose(J, [[-1.0, -1.0], [1.0, 0.0]], atol=1e-12)
    plan = constant_plan(np.diag([100.0, 50.0]), np.diag([20.0, 10.0]))
    Kpt, Kvt = to_joint_space(plan, np.stack([J, J]), kp_pd=1.0, kv_pd=[0.2, 0.2])
    np.testing.assert_allclose(Kpt[0], [[151.0, 100.0], [100.0, 101.0]], atol=1e-10)
    np.testing.assert_allclose(Kvt[1], [[30.2, 20.0], [20.0, 20.2]], atol=1e-10)
    # torque law: τ = Kθp(θ_t - θ) + Kθv(θ̇_t - θ̇) + Jᵀ ū
    # dθ = (0.01, 0), dθ̇ = (0, 0.1), ū = (1, 2): Jᵀ ū = (1, -1)
    tau = joint_torque(
        theta - [0.01, 0.0],
        np.array([0.0, -0.1]),
        theta_ref=theta,
        thetad_ref=np.zeros(2),
        kp_theta=Kpt[0],
        kv_theta=Kvt[0],
        jacobian=J,
        u_ref=np.array([1.0, 2.0]),
    )
    np.testing.assert_allclose(tau, [1.51 + 2.0 + 1.0, 1.0 + 2.02 - 1.0], atol=1e-10)


def test_joint_stiffness_matches_task_space_spring():
    """For a small joint error, Jᵀ Kp J δθ equals Jᵀ of the task-space spring
    force Kp (x(θ_t) - x(θ)) to first order (virtual work)."""
    theta_t = np.array([0.4, 1.1])
    Kp = np.array([[300.0, 40.0], [40.0, 80.0]])
    plan = constant_plan(Kp, np.zeros((2, 2)), T=1)
    J = planar_jacobian(theta_t)
    Kpt, _ = to_joint_space(plan, J[None], kp_pd=0.0, kv_pd=0.0)
    dtheta = np.array([1e-5, -2e-5])
    theta = theta_t - dtheta
    spring = J.T @ Kp @ (planar_fk(theta_t) - planar_fk(theta))
    np.testing.assert_allclose(Kpt[0] @ dtheta, spring, rtol=1e-4)


def test_joint_torque_batches_over_time():
    rng = np.random.default_rng(0)
    T, n, d = 4, 3, 2
    args = dict(
        theta_ref=rng.standard_normal((T, n)),
        thetad_ref=rng.standard_normal((T, n)),
        kp_theta=rng.standard_normal((T, n, n)),
        kv_theta=rng.standard_normal((T, n, n)),
        jacobian=rng.standard_normal((T, d, n)),
        u_ref=rng.standard_normal((T, d)),
    )
    th, thd = rng.standard_normal((T, n)), rng.standard_normal((T, n))
    tau = joint_torque(th, thd, **args)
    for i in range(T):
        one = joint_torque(th[i], thd[i], **{k: v[i] for k, v in args.items()})
        np.testing.assert_allclose(tau[i], one)


def test_joint_space_bad_input():
    plan = constant_plan(np.eye(2), np.eye(2))
    with pytest.raises(ValueError, match="jacobians"):
        to_joint_space(plan, np.zeros((3, 2, 2)), 1.0, 1.0)
    with pytest.raises(ValueError, match="kp_pd"):
        to_joint_space(plan, np.zeros((2, 2, 3)), np.ones(2), 1.0)
    with pytest.raises(ValueError, match="jacobians"):
        to_joint_space(plan, np.full((2, 2, 2), np.nan), 1.0, 1.0)
    with pytest.raises(ValueError, match="u_ref"):
        joint_torque(
            np.zeros(2),
            np.zeros(2),
            theta_ref=np.zeros(2),
            thetad_ref=np.zeros(2),
            kp_theta=np.eye(2),
            kv_theta=np.eye(2),
            jacobian=np.eye(2),
            u_ref=np.zeros(3),
        )


def test_plan_force_is_eq2_mean():
    t, q, qd, u, *_ = (
        np.linspace(0, 1, 11),
        *linear_gaussian_demos(
            0, 5, np.linspace(0, 1, 11), np.full(11, 50.0), np.full(11, 5.0), np.full(11, 0.01), np.full(11, 0.1)
        ),
    )
    plan = fit_gains(q, qd, u, t)
    x, v = q[0, 3], qd[0, 3]
    expected = plan.Kp[3] @ (plan.q_mean[3] - x) + plan.Kv[3] @ (plan.qd_mean[3] - v) + plan.u_mean[3]
    np.testing.assert_allclose(plan.force(3, x, v), expected)
    assert plan.settings["K0p"] == 100.0 and plan.settings["per_dof"] is True


# ---------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------


def _ok(D=3, T=6, d=2):
    rng = np.random.default_rng(0)
    return (
        rng.standard_normal((D, T, d)),
        rng.standard_normal((D, T, d)),
        rng.standard_normal((D, T, d)),
        np.linspace(0.0, 1.0, T),
    )


def _with(i, value):
    args = list(_ok())
    args[i] = value
    return args


def _nan_q():
    q, qd, u, t = _ok()
    q[1, 2, 0] = np.nan
    return [q, qd, u, t]


@pytest.mark.parametrize(
    "args, kwargs, match",
    [
        (_ok(D=1), {}, "at least 2 demonstrations"),
        (_with(2, np.zeros((3, 7, 2))), {}, "T=7"),
        (_with(1, np.zeros((2, 6, 2))), {}, "demonstrations but q has 3"),
        (_with(2, np.zeros((3, 6, 3))), {}, "d=3"),
        (_with(0, np.zeros((6, 2))), {}, "shape \\(n_demos, T, d\\)"),
        (_with(0, [np.zeros((6, 2)), np.zeros((5, 2)), np.zeros((6, 2))]), {}, "different lengths"),
        (_with(3, np.linspace(0.0, 1.0, 5)), {}, "t has 5"),
        (_with(3, np.array([0.0, 0.1, 0.1, 0.2, 0.3, 0.4])), {}, "strictly increasing"),
        (_with(3, np.array([0.0, 0.2, 0.1, 0.3, 0.4, 0.5])), {}, "strictly increasing"),
        (_with(3, np.array([0.0, 0.1, np.nan, 0.3, 0.4, 0.5])), {}, "t contains NaN"),
        (_nan_q(), {}, "q contains NaN"),
        (_with(2, np.full((3, 6, 2), np.inf)), {}, "u contains NaN"),
        (_ok(), {"sigma": 0.0}, "sigma"),
        (_ok(), {"sigma": -1.0}, "sigma"),
        (_ok(), {"sigma": np.nan}, "sigma"),
        (_ok(), {"wp": 0.0}, "wp"),
        (_ok(), {"wv": -1.0}, "wv"),
        (_ok(), {"K0p": -5.0}, "K0p"),
        (_ok(), {"K0v": [1.0, 2.0, 3.0]}, "K0v"),
        (_ok(), {"constraint": "project"}, "constraint"),
    ],
)
def test_bad_input_raises_clear_value_error(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        fit_gains(*args, **kwargs)


def test_sequence_of_equal_length_demos_is_accepted():
    q, qd, u, t = _ok()
    a = fit_gains(list(q), list(qd), list(u), t)
    b = fit_gains(q, qd, u, t)
    np.testing.assert_allclose(a.Kp, b.Kp)


# ---------------------------------------------------------------------------
# plot (Fig. 5)
# ---------------------------------------------------------------------------


def test_plot_gains_like_fig5(tmp_path):
    from matplotlib.figure import Figure

    from lfd.plots.impedance import plot_gains

    t, q, qd, u = diverging_demos()
    plan = fit_gains(q, qd, u, t)
    fig = plot_gains(
        plan, stage_bounds=[(0.0, 5.0), (5.0, 15.0)], title="position gains - test", stage_names=["grasp", "pull"]
    )
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert len(ax.lines) == 3
    for line, k in zip(ax.lines, range(3)):
        np.testing.assert_allclose(line.get_ydata(), plan.Kp[:, k, k])
    assert [tx.get_text() for tx in ax.get_legend().get_texts()] == [
        "x (side to side)",
        "y (in and out)",
        "z (up and down)",
    ]
    assert len(ax.patches) == 2
    fig.savefig(tmp_path / "gains.png")
    assert (tmp_path / "gains.png").stat().st_size > 0
    # on given axes, with boundaries and the velocity gains
    import matplotlib.pyplot as plt

    fig2, ax2 = plt.subplots()
    out = plot_gains(plan, ax=ax2, stage_bounds=[5.0], which="Kv", labels=("a",))
    assert out is fig2 and len(ax2.patches) == 2
    assert [tx.get_text() for tx in ax2.get_legend().get_texts()] == ["a", "dof 1", "dof 2"]
    with pytest.raises(ValueError, match="stage_bounds"):
        plot_gains(plan, stage_bounds=[(3.0, 1.0)])
    plt.close("all")
