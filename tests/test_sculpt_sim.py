"""The sculpting world against independent facts (analytic responses, physics)."""

import math

import numpy as np
import pytest

from lfd.align.derivatives import estimate_derivatives
from lfd.sim.errors import SimulationDiverged
from lfd.sim.sculpt.device import SculptWorld
from lfd.sim.sculpt.params import DemonstratorParams, DeviceParams, MediumParams, SensorParams
from lfd.sim.sculpt.teacher import (
    SculptTaskParams,
    min_jerk,
    synthesize_demos,
)


def analytic_step(t, F, M, D, K):
    """x(t) of M x'' + D x' + K x = F from rest (underdamped case)."""
    wn = math.sqrt(K / M)
    zeta = D / (2 * math.sqrt(K * M))
    assert zeta < 1
    wd = wn * math.sqrt(1 - zeta**2)
    return F / K * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))


def test_admittance_step_response_matches_analytic_solution():
    # Tool in air (x_n < 0): no medium force; a parallel force step and a
    # normal pull-away step must follow M x'' + D x' + K x = f exactly.
    world = SculptWorld()
    dev = world.device
    n = 20000  # 20 s
    F = (-2.0, 3.0)
    traj = world.simulate(lambda k, t, x, v: F, n, x0=(-1e-9, 0.0))
    t = traj.t
    for i in range(2):
        ref = analytic_step(t, F[i], dev.mass_kg, dev.damping_Ns_m, dev.stiffness_N_m)
        err = np.max(np.abs(traj.x[:, i] - (ref if i else ref - 1e-9)))
        assert err < 2e-3 * abs(F[i] / dev.stiffness_N_m)  # O(dt) integrator error
    assert np.allclose(traj.f_env, 0.0)
    # final value theorem: x -> F/K
    assert traj.x[-1, 1] == pytest.approx(F[1] / dev.stiffness_N_m, rel=0.02)


def test_medium_resistance_grows_with_depth_and_speed_and_is_plastic():
    w = SculptWorld()
    f_shallow, _ = w.env_force(0.005, 0.004, 0.0)
    f_deep, _ = w.env_force(0.015, 0.004, 0.0)
    f_fast, _ = w.env_force(0.015, 0.008, 0.0)
    assert f_shallow < 0 and f_deep < f_shallow and f_fast < f_deep  # opposes insertion, grows
    # plastic: a tool at rest inside the clay feels no restoring force
    assert w.env_force(0.015, 0.0, 0.0) == (0.0, 0.0)
    # in air nothing acts
    assert w.env_force(-0.001, 0.01, 0.01) == (0.0, 0.0)


def test_parallel_resistance_couples_to_normal_states():
    w = SculptWorld()
    _, fp_shallow = w.env_force(0.005, 0.0, 0.01)
    _, fp_deep = w.env_force(0.015, 0.0, 0.01)
    _, fp_pressing = w.env_force(0.015, 0.003, 0.01)
    assert fp_deep < fp_shallow < 0  # more mass pushed at depth (depth x contact)
    assert fp_pressing < fp_deep  # normal load adds friction: coupling to xd_n
    # no coupling from parallel to normal (c_n = 0)
    assert w.env_force(0.01, 0.002, 0.0)[0] == w.env_force(0.01, 0.002, 0.02)[0]


def test_execute_interpolates_force_profile_and_reports_divergence():
    w = SculptWorld()
    t = np.linspace(0, 1, 11)
    f = np.zeros((11, 2))
    f[:, 1] = 1.0
    traj = w.execute(t, f, x0=(-0.01, 0.0))
    assert traj.t.shape[0] == 1001 and traj.x[-1, 1] > 0
    with pytest.raises(SimulationDiverged, match="sim.device"):
        w.execute(t, np.full((11, 2), 1e6))
    with pytest.raises(ValueError, match="finite"):
        w.execute(t, np.full((11, 2), np.nan))


def test_invalid_device_and_medium_parameters():
    with pytest.raises(ValueError, match="mass_kg"):
        DeviceParams(mass_kg=-1)
    with pytest.raises(ValueError, match="delta"):
        MediumParams(delta=0.0)


def test_min_jerk_boundary_conditions():
    t = np.linspace(0, 2, 2001)
    x, xd, xdd = min_jerk(t, 0.5, 1.0, 0.0, 0.01)
    assert x[0] == 0 and x[-1] == pytest.approx(0.01)
    assert np.max(xd) == pytest.approx(1.875 * 0.01 / 1.0, rel=1e-3)  # peak speed of min-jerk
    assert np.trapezoid(xd, t) == pytest.approx(0.01, rel=1e-3)


def test_derivative_estimates_of_a_known_signal():
    dt = 1e-3
    t = np.arange(0, 4, dt)
    x = 0.01 * np.sin(2 * np.pi * 0.5 * t)
    xd, xdd = estimate_derivatives(x[:, None], dt, 20.0)
    w = 2 * np.pi * 0.5
    sl = slice(200, -200)
    assert np.allclose(xd[sl, 0], 0.01 * w * np.cos(w * t[sl]), atol=1e-4)
    assert np.allclose(xdd[sl, 0], -0.01 * w**2 * np.sin(w * t[sl]), atol=2e-3)


@pytest.fixture(scope="module")
def tiny_task():
    return SculptTaskParams(
        depths_m=(0.004, 0.006, 0.008),
        insertion_speeds_m_s=(0.005, 0.004, 0.003),
        parallel_speeds_m_s=(0.010, 0.008, 0.006),
        parallel_length_m=0.01,
    )


def test_synthesis_is_deterministic_per_seed_and_human_like(tiny_task):
    w = SculptWorld()
    args = (w, tiny_task, DemonstratorParams(), SensorParams())
    a = synthesize_demos(*args, seed=3)
    b = synthesize_demos(*args, seed=3)
    c = synthesize_demos(*args, seed=4)
    for da, db in zip(a, b):
        for k in da.channels:
            np.testing.assert_array_equal(da[k], db[k])
    assert not np.array_equal(a[0]["f_N"], c[0]["f_N"])
    # deeper demos take longer; each reaches about its depth and the common length
    lengths = [d.n_samples for d in a]
    assert lengths == sorted(lengths)
    for d, depth in zip(a, tiny_task.depths_m):
        assert d["x_true_m"][-1, 0] == pytest.approx(d.meta["depth_m"], rel=0.05)
        assert d.meta["depth_m"] == pytest.approx(depth, rel=0.1)
        assert d["x_true_m"][-1, 1] == pytest.approx(tiny_task.parallel_length_m, rel=0.05)
        assert d["x_true_m"][:, 1].max() < 1.10 * tiny_task.parallel_length_m  # no large overshoot
    # encoder quantisation: 1 um multiples
    x = a[0]["x_m"] / 1e-6
    assert np.allclose(x, np.round(x))
    # force sensor is noisy around the true applied force, forces in the few-N range
    r = a[2]["f_N"] - a[2]["f_true_N"]
    assert 0.005 < r.std() < 0.02
    assert 0.5 < np.abs(a[2]["f_N"]).max() < 20


def test_task_params_validation():
    with pytest.raises(ValueError, match="depths_m"):
        SculptTaskParams(depths_m=(0.01, -0.01, 0.02))
    with pytest.raises(ValueError, match="one per demonstration"):
        SculptTaskParams(depths_m=(0.01, 0.02))
    with pytest.raises(ValueError, match="insertion_speeds_m_s"):
        SculptTaskParams(insertion_speeds_m_s=(0.005, 0.0, 0.003))
