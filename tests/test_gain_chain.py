"""The data gain K̂ = -Σ̂uq/Σ̂qq and its window (lfd.experiments.gain_chain) on synthetic data with known laws."""

import numpy as np
import pytest

from lfd.experiments.gain_chain import chain_stats, data_gain, force_window, pull_axes, stage_time_base
from lfd.registration import TPS, warp_trajectory


def _spring_demos(k, D=200, T=60, sd_q=0.03, noise_N=0.2, seed=0):
    """D demos of a spring law u = -k (q - q̄_t) + ū_t + noise, each at its own offset from q̄_t."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 3.0, T)
    qbar = 0.1 + 0.2 * t / t[-1]
    ubar = 3.0 + 0.0 * t
    q = qbar + sd_q * rng.standard_normal((D, 1)) + 0.005 * rng.standard_normal((D, T))
    u = ubar - k * (q - qbar) + noise_N * rng.standard_normal((D, T))
    return t, q, u


@pytest.mark.parametrize("k", [40.0, -60.0])
def test_gain_of_a_spring_law_is_its_stiffness(k):
    t, q, u = _spring_demos(k)
    g = data_gain(q, u, np.ones(t.size, bool), t=t, sigma_s=1.0)
    assert g.K_raw_N_m == pytest.approx(k, rel=0.05)
    assert g.K_win_N_m == pytest.approx(k, rel=0.05)
    assert 0.0 < g.K_raw_se_N_m < 0.1 * abs(k)
    assert g.pos_sd_m == pytest.approx(np.sqrt(0.03**2 + 0.005**2), rel=0.15)
    assert g.u_mean_N == pytest.approx(3.0, abs=0.3)


def test_forces_that_do_not_depend_on_position_give_no_gain():
    rng = np.random.default_rng(3)
    q = rng.standard_normal((400, 30)) * 0.02
    u = 2.0 + rng.standard_normal((400, 30))
    g = data_gain(q, u, np.ones(30, bool))
    assert abs(g.K_raw_N_m) < 4 * g.K_raw_se_N_m + 1e-9
    assert np.isnan(g.K_win_N_m)  # no times given: no windowed estimate


def test_a_common_scale_of_positions_and_forces_keeps_the_gain():
    # an affine warp that stretches the scene by s along the pull maps q -> s q and, through its
    # Jacobian (Sec. V-A), u -> s u: K̂ = -cov(u, q)/var(q) is unchanged
    t, q, u = _spring_demos(30.0, D=50)
    s = 1.4
    f = TPS.affine(np.diag([s, 1.0, 1.0]), np.array([0.2, 0.0, 0.0]))
    qw, uw = np.empty_like(q), np.empty_like(u)
    for d in range(q.shape[0]):
        p = np.c_[q[d], np.zeros((t.size, 2))]
        F = np.c_[u[d], np.zeros((t.size, 2))]
        w = warp_trajectory(f, p, forces=F)
        qw[d], uw[d] = w.positions[:, 0], w.forces[:, 0]
    W = np.ones(t.size, bool)
    assert data_gain(qw, uw, W).K_raw_N_m == pytest.approx(data_gain(q, u, W).K_raw_N_m, rel=1e-9)
    assert np.allclose(qw, s * q + 0.2) and np.allclose(uw, s * u)


def test_grasp_relative_positions_remove_each_demos_offset():
    # the same spring law about each demo's own start: absolute positions carry the offsets of the
    # scenes (uncorrelated with the force), positions from the grasp point recover the law
    rng = np.random.default_rng(5)
    D, T, k = 300, 40, 50.0
    t = np.linspace(0, 2, T)
    stage = (t >= 0.5).astype(int)
    pull = np.clip((t - 0.5) / 1.5, 0, 1) * 0.2
    extra = 0.02 * rng.standard_normal((D, 1)) * pull / 0.2  # how much further this demo pulls
    start = 0.3 * rng.standard_normal((D, 1))  # where its scene put the end
    q1 = start + pull + extra
    u1 = 4.0 - k * extra + 0.1 * rng.standard_normal((D, T))
    q = np.zeros((D, T, 1, 3))
    u = np.zeros((D, T, 1, 3))
    q[..., 0, 0], u[..., 0, 0] = q1, u1
    rel = chain_stats(q, u, stage, t, 1, relative=True, sigma_s=None)[0]
    ab = chain_stats(q, u, stage, t, 1, sigma_s=None)[0]
    assert rel.K_raw_N_m == pytest.approx(k, rel=0.1)
    assert abs(ab.K_raw_N_m) < 0.2 * k  # diluted by the scenes' offsets


def test_force_window_runs_from_the_first_step_above_the_threshold_to_the_end_of_the_stage():
    stage = np.r_[np.zeros(10, int), np.ones(20, int), 2 * np.ones(5, int)]
    u = np.r_[5 * np.ones(10), np.linspace(0, 4, 20), 5 * np.ones(5)]
    W = force_window(u, stage, 1, threshold_N=1.0)
    first = 10 + int(np.argmax(np.linspace(0, 4, 20) > 1.0))
    assert np.flatnonzero(W).tolist() == list(range(first, 30))
    assert not force_window(np.zeros(35), stage, 1).any()


def test_pull_axes_are_the_horizontal_direction_of_the_mean_force():
    T = 20
    stage = (np.arange(T) >= 5).astype(int)
    u = np.zeros((T, 2, 3))
    u[:, 0] = [3.0, 0.0, -2.0]  # the arm pulls along +x (and presses down)
    u[:, 1] = [-1.0, 1.0, 5.0]
    u[:5] = [[0.0, 9.0, 0.0]]  # the reach: not part of the pull
    ax = pull_axes(u, stage, 1)
    assert np.allclose(ax[0], [1, 0, 0]) and np.allclose(ax[1], np.array([-1, 1, 0]) / np.sqrt(2))
    with pytest.raises(ValueError, match="stage label 3"):
        pull_axes(u, stage, 3)


def test_stage_time_base_puts_every_stage_boundary_on_the_same_sample():
    def demo(n0, n1):
        t = np.arange(n0 + n1) * 0.01
        st = np.r_[np.zeros(n0, int), np.ones(n1, int)]
        x = np.r_[np.linspace(0, 1, n0, endpoint=False), 1 + np.linspace(0, 1, n1, endpoint=False)]
        return {"t_s": t, "stage": st, "x": x}

    t, st, out = stage_time_base([demo(30, 70), demo(45, 50)], 0, ["x"])
    assert t.size == 100 and st.tolist() == [0] * 30 + [1] * 70
    # x is the stage phase in both demos, so both resample to the reference's phase exactly (up to
    # the last stage's final samples, past the shorter demo's last one, which hold its last value)
    inside = out["x"][0] <= 1 + 49 / 50
    assert inside.sum() == 99
    assert np.allclose(out["x"][0][inside], out["x"][1][inside], atol=1e-9)


def test_bad_input():
    q = np.zeros((3, 5))
    with pytest.raises(ValueError, match="empty"):
        data_gain(q, q, np.zeros(5, bool))
    with pytest.raises(ValueError, match="shape"):
        data_gain(q, np.zeros((3, 4)), np.ones(5, bool))
    with pytest.raises(ValueError, match="at least 2"):
        data_gain(q[:1], q[:1], np.ones(5, bool))


def test_gains_table_reads_the_cells_plan_and_the_warped_demos(tmp_path):
    # warped, aligned demos of a spring law along x (arm 0 pulls +x, arm 1 -x) with K̂ = +30 N/m;
    # the plan fitted to them with the prior K0p = 1500 N/m lies between the two
    from types import SimpleNamespace

    from lfd.data import save_arrays
    from lfd.experiments.gain_chain import gains_table
    from lfd.impedance import fit_variable_impedance

    rng = np.random.default_rng(2)
    D, T, k = 5, 200, 30.0
    t = np.arange(T) * 0.02
    stage = (t >= 1.0).astype(int)
    ubar = np.where(stage == 1, 4.0, 0.0)
    off = 0.03 * rng.standard_normal((D, 1))
    q = np.zeros((D, T, 6))
    u = np.zeros((D, T, 6))
    for a, sgn in enumerate((1.0, -1.0)):
        q[:, :, 3 * a] = sgn * (0.5 + 0.1 * t + off)
        u[:, :, 3 * a] = sgn * (ubar - k * off + 0.05 * rng.standard_normal((D, T)))
        q[:, :, 3 * a + 1] = 0.01 * rng.standard_normal((D, 1))
        u[:, :, 3 * a + 1] = 0.1 * rng.standard_normal((D, T))
    plan = fit_variable_impedance({"q": q, "u": u, "t": t}, K0p=1500.0, K0v=197.5, sigma=1.0)
    cell, warped = tmp_path / "cell", tmp_path / "warped"
    save_arrays(warped / "tighten.npz", {"t_s": t, "q_m": q, "u_N": u, "stage": stage})
    save_arrays(
        cell / "plan.npz",
        {"tighten.Kp": np.einsum("tii->ti", plan.Kp), "tighten.stage": stage},
        {"settings": {"K0p": 1500.0, "sigma": 1.0}},
    )
    study = SimpleNamespace(
        task="rope",
        scenes=["length_m=1.6"],
        variants=["method=ours", "method=kinematic"],
        seeds=[0],
        stages=["tighten"],
    )
    files = SimpleNamespace(
        cell=lambda sc, v, s: cell if v == "method=ours" else tmp_path / "none", warped=lambda sc, s: warped
    )
    md = gains_table(study, files)
    assert md.startswith("## Learned gains in the force-driven window") and "drop to zero" in md
    row = [ln for ln in md.splitlines() if ln.startswith("| length_m=1.6")]
    assert len(row) == 1 and "method=kinematic" not in md.split("|---")[-1]
    cells = [c.strip() for c in row[0].strip("|").split("|")]
    kp, frac, w, khat = float(cells[3].split()[0]), float(cells[4]), float(cells[5]), float(cells[6].split()[0])
    assert khat == pytest.approx(k, rel=0.2)
    assert k < kp < 1500.0 and frac == pytest.approx(kp / 1500.0, abs=0.01)
    assert 0.0 < w < 1.0
    assert "> 0" in cells[7]


def test_the_sign_of_the_data_gain_is_read_over_every_seed_and_arm():
    from lfd.experiments.gain_chain import _sign_text

    assert _sign_text([3.0, 12.0]).startswith("> 0 on every")
    assert _sign_text([-3.0, -12.0]).startswith("< 0 on every")
    mixed = _sign_text([-11.0, 23.0, 1.0, -2.0])  # a positive mean over a mixed range is not "> 0"
    assert mixed.startswith("mixed (2 of 4") and "prior's share" in mixed
    assert "prior" not in _sign_text([-1.0, 2.0], prior=False)
