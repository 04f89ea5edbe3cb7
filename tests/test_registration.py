"""Tests for lfd.registration: TPS, TPS-RPM and trajectory warping."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from lfd.registration import (
    TPS,
    RegistrationError,
    TPSFitter,
    TPSRPMResult,
    orthonormalize,
    sinkhorn,
    tps_rpm,
    warp_forces,
    warp_poses,
    warp_trajectory,
)


def _cloud(n=60, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.3, 0.3, (n, 3))


def _smooth_warp(x):
    return x + 0.03 * np.sin(4 * x[:, [1, 2, 0]]) + [0.05, -0.02, 0.01]


def _rope(n=120, length=1.3):
    """S-shaped rope centre line on a table (m)."""
    u = np.linspace(0, 1, n)
    return np.c_[length * (u - 0.5) + 0.6, 0.2 * np.sin(2 * np.pi * u), 0.005 + 0.002 * np.sin(6 * np.pi * u)]


def _fd_jacobian(f, q, h=1e-6):
    cols = [(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(3)]
    return np.stack(cols, axis=2)


# ------------------------------------------------------------------- TPS
def test_tps_small_lambda_interpolates():
    x = _cloud()
    y = _smooth_warp(x)
    for lam in (1e-8, 0.0):
        f = TPS().fit(x, y, regularization=lam)
        assert np.max(np.abs(f(x) - y)) < 1e-6


def test_tps_reproduces_affine_with_zero_bending():
    x = _cloud()
    A = np.array([[1.2, 0.1, 0.0], [-0.05, 0.9, 0.2], [0.1, 0.0, 1.1]])
    b = np.array([0.3, -0.1, 0.2])
    f = TPS().fit(x, x @ A + b, regularization=0.5)
    np.testing.assert_allclose(f.lin_, A, atol=1e-10)
    np.testing.assert_allclose(f.trans_, b, atol=1e-10)
    assert f.bending_energy() < 1e-16
    q = _cloud(20, seed=3) * 3  # also away from the centres
    np.testing.assert_allclose(f(q), q @ A + b, atol=1e-10)
    np.testing.assert_allclose(f.jacobian(q), np.broadcast_to(A.T, (20, 3, 3)), atol=1e-10)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(-0.5, 0.5), min_size=12, max_size=12), st.floats(1e-6, 1.0))
def test_tps_affine_property(vals, lam):
    A = np.eye(3) + np.reshape(vals[:9], (3, 3))
    if abs(np.linalg.det(A)) < 0.05:
        A = np.eye(3)
    b = np.array(vals[9:])
    x = _cloud(30, seed=1)
    f = TPS().fit(x, x @ A + b, regularization=lam)
    np.testing.assert_allclose(f(x), x @ A + b, atol=1e-8)
    assert f.bending_energy() < 1e-12


def test_tps_jacobian_matches_central_differences():
    x = _cloud()
    f = TPS().fit(x, _smooth_warp(x), regularization=1e-3, rot_reg=(1e-4, 1e-4, 0.1))
    q = _cloud(25, seed=7) * 1.2
    J = f.jacobian(q)
    assert J.shape == (25, 3, 3)
    np.testing.assert_allclose(J, _fd_jacobian(f, q), atol=1e-6)
    assert f.jacobian(q[0]).shape == (3, 3)
    assert f(q[0]).shape == (3,)


def test_tps_bending_energy_nonnegative_and_constraint():
    x = _cloud()
    f = TPS().fit(x, _smooth_warp(x), regularization=1e-2)
    assert f.bending_energy() > 0
    np.testing.assert_allclose(np.c_[np.ones(len(x)), x].T @ f.w_, 0, atol=1e-12)


def test_tps_fast_and_direct_solvers_agree():
    x = _cloud()
    x[:, 2] *= 0.01  # nearly planar, like a towel
    y = _smooth_warp(x)
    w = np.random.default_rng(2).uniform(0, 1, len(x))
    w[:4] = 0
    F = TPSFitter(x)
    assert F.P is not None
    for lam in (1e-4, 1e-2):
        a = F.fit(y, w, lam, rot_reg=(1e-4, 1e-3, 0.1))
        b = F.fit(y, w, lam, rot_reg=(1e-4, 1e-3, 0.1), method="direct")
        np.testing.assert_allclose(a(x), b(x), atol=1e-8)
        np.testing.assert_allclose(a.lin_, b.lin_, atol=1e-7)


def test_tps_planar_cloud_with_rot_reg():
    x = _cloud()
    x[:, 2] = 0.0  # exactly planar: the z row of B is fixed by rot_reg only
    y = x * [1.3, 0.8, 1.0] + [0.1, 0, 0]
    f = TPS().fit(x, y, regularization=1e-3, rot_reg=(1e-4, 1e-4, 0.1))
    np.testing.assert_allclose(f(x), y, atol=1e-4)
    np.testing.assert_allclose(f.lin_[2], [0, 0, 1], atol=1e-8)


def test_tps_zero_weight_point_is_ignored():
    x = _cloud()
    A = np.diag([1.1, 0.9, 1.0])
    y = x @ A
    y[5] += 0.5  # corrupted, but weight 0
    w = np.ones(len(x))
    w[5] = 0
    f = TPS().fit(x, y, regularization=1e-3, weights=w)
    np.testing.assert_allclose(f.lin_, A, atol=1e-8)


def test_tps_bad_input():
    x = _cloud()
    with pytest.raises(ValueError, match="src"):
        TPS().fit(x[:, :2], x)
    with pytest.raises(ValueError, match="dst"):
        TPS().fit(x, x[:-1])
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        TPS().fit(bad, x)
    with pytest.raises(ValueError, match="regularization"):
        TPS().fit(x, x, regularization=-1)
    with pytest.raises(ValueError, match="rot_reg"):
        TPS().fit(x, x, rot_reg=(1, 2))
    with pytest.raises(ValueError, match="weights"):
        TPS().fit(x, x, weights=-np.ones(len(x)))
    with pytest.raises(ValueError, match="points"):
        TPS().fit(x, x)(np.zeros((4, 2)))


# --------------------------------------------------------------- TPS-RPM
def test_sinkhorn_rows_and_columns_bounded():
    rng = np.random.default_rng(0)
    aff = rng.uniform(0, 1, (30, 40))
    aff[:, 5] = 0.0  # a zero-mass column must not crash anything
    P = sinkhorn(aff, 0.1, 50)
    assert np.all(P.sum(1) <= 1 + 1e-12)
    assert np.all(P.sum(0) <= 1 + 1e-6)
    assert np.all(P[:, 5] == 0)


def test_tps_rpm_recovers_scaling_with_outliers():
    rng = np.random.default_rng(4)
    x = _rope(200)  # ~8 mm spacing, like a 5 mm voxel-filtered rope cloud
    c = x.mean(0)
    S = np.diag([160 / 130, 160 / 130, 1.0])
    y = (x - c) @ S + c
    lo, hi = y.min(0) - [0.1, 0.1, 0], y.max(0) + [0.1, 0.1, 0.1]
    out = rng.uniform(lo, hi, (50, 3))  # 20 % of the target
    tgt = np.vstack([y, out])[rng.permutation(len(y) + 50)]
    res = tps_rpm(x, tgt)
    assert isinstance(res, TPSRPMResult)
    err = np.linalg.norm(res.forward(x) - y, axis=1)
    assert err.mean() < 0.005, err.mean()
    assert np.median(err) < 0.002
    J = res.forward.jacobian(x[20:190:30])
    np.testing.assert_allclose(J, np.broadcast_to(S, J.shape), atol=0.06)
    assert res.backward is not None
    assert res.correspondence.shape == (len(x), len(tgt))
    # the outliers keep little correspondence mass
    is_out = np.zeros(len(tgt), bool)
    is_out[np.isin(tgt, out).all(axis=1)] = True
    col = res.correspondence.sum(axis=0)
    assert col[is_out].mean() < 0.2 * col[~is_out].mean()
    assert np.isfinite(res.cost) and res.cost >= 0


def test_tps_rpm_invariant_to_target_permutation():
    rng = np.random.default_rng(5)
    x = _rope(100)
    y = x * [1.1, 1.1, 1.0] + rng.normal(0, 0.001, x.shape)
    perm = rng.permutation(len(y))
    a = tps_rpm(x, y)
    b = tps_rpm(x, y[perm])
    q = x[::7] + [0, 0, 0.03]
    np.testing.assert_allclose(a.forward(q), b.forward(q), atol=1e-7)
    np.testing.assert_allclose(a.forward.jacobian(q), b.forward.jacobian(q), atol=1e-5)
    np.testing.assert_allclose(a.correspondence[:, perm], b.correspondence, atol=1e-7)
    assert abs(a.cost - b.cost) <= 1e-7 * max(1.0, abs(a.cost))


def test_tps_rpm_unidirectional_and_tuple_unpacking():
    x = _rope(200)
    y = x + [0.02, -0.01, 0.0]
    res = tps_rpm(x, y, bidirectional=False)
    assert res.backward is None
    f, cost = res
    assert np.linalg.norm(f(x) - y, axis=1).mean() < 3e-3
    assert cost == res.cost


def test_tps_rpm_is_deterministic_and_float64():
    x = _rope(80)
    y = x * [1.2, 1.2, 1]
    a = tps_rpm(x.astype(np.float32), y)
    b = tps_rpm(x, y)
    assert a.forward.w_.dtype == np.float64
    np.testing.assert_allclose(a.forward(x), b.forward(x), atol=1e-6)


def test_tps_rpm_far_outliers_and_zero_mass_columns():
    x = _rope(200)
    far = np.full((7, 3), 1e3) + np.arange(21).reshape(7, 3)  # affinities underflow to exactly 0
    y = np.vstack([x + 0.01, far])
    res = tps_rpm(x, y, density_prior=False)
    assert np.all(np.isfinite(res.correspondence))
    assert res.correspondence[:, -7:].sum() < 1e-6
    assert np.linalg.norm(res.forward(x) - (x + 0.01), axis=1).mean() < 1e-3


def test_tps_rpm_bad_input():
    x = _rope(50)
    with pytest.raises(ValueError, match="source"):
        tps_rpm(np.zeros((0, 3)), x)
    with pytest.raises(ValueError, match="target"):
        tps_rpm(x, x[:3])
    with pytest.raises(ValueError, match="shape"):
        tps_rpm(x[:, :2], x)
    bad = x.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        tps_rpm(x, bad)
    with pytest.raises(ValueError, match="rad_final"):
        tps_rpm(x, x, rad_final=0)
    with pytest.raises(ValueError, match="kernel"):
        tps_rpm(x, x, kernel="cauchy")
    with pytest.raises(RegistrationError):
        tps_rpm(x, x, min_matched_fraction=1.5)


# ----------------------------------------------------------------- warping
def _rigid_tps(R, t):
    return TPS.affine(R.T, t)  # f(x) = x @ R^T + t = R x + t


def test_warp_poses_and_forces_rigid():
    rng = np.random.default_rng(0)
    Rw = Rotation.from_euler("xyz", [0.3, -0.2, 0.9]).as_matrix()
    f = _rigid_tps(Rw, np.array([0.1, 0.2, 0.0]))
    q = rng.uniform(-0.5, 0.5, (10, 3))
    Rs = Rotation.random(10, random_state=1).as_matrix()
    F = rng.normal(size=(10, 3))
    tau = rng.normal(size=(10, 3))
    pos, rot = warp_poses(f, q, Rs)
    np.testing.assert_allclose(pos, q @ Rw.T + [0.1, 0.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(rot, Rw @ Rs, atol=1e-10)
    Fw, tw = warp_forces(f, q, F, tau)
    np.testing.assert_allclose(Fw, F @ Rw.T, atol=1e-12)
    np.testing.assert_allclose(tw, tau @ Rw.T, atol=1e-12)
    quats = Rotation.from_matrix(Rs).as_quat()
    _, rq = warp_poses(f, q, quats)
    assert rq.shape == (10, 4)
    np.testing.assert_allclose(Rotation.from_quat(rq).as_matrix(), Rw @ Rs, atol=1e-10)


def test_warp_trajectory_nonrigid():
    x = _rope(80)
    f = tps_rpm(x, x * [1.3, 1.3, 1.0], n_iter=15).forward
    T = 25
    q = x[::3][:T] + [0, 0, 0.02]
    Rs = Rotation.random(T, random_state=3).as_matrix()
    F = np.tile([0.0, 0.0, -5.0], (T, 1))
    out = warp_trajectory(f, q, rotations=Rs, forces=F)
    assert out.positions.shape == (T, 3) and out.torques is None
    np.testing.assert_allclose(np.linalg.det(out.rotations), 1.0, atol=1e-10)
    np.testing.assert_allclose(
        np.einsum("tji,tjk->tik", out.rotations, out.rotations), np.broadcast_to(np.eye(3), (T, 3, 3)), atol=1e-10
    )
    np.testing.assert_allclose(out.forces, np.einsum("tga,ta->tg", f.jacobian(q), F))
    assert np.all(np.abs(out.forces[:, 2] + 5.0) < 0.5)  # vertical force stays vertical-ish
    with pytest.raises(ValueError, match="forces"):
        warp_trajectory(f, q, forces=F[:-1])
    with pytest.raises(ValueError, match="rotations"):
        warp_trajectory(f, q, rotations=Rs[:, :2])


def test_orthonormalize():
    rng = np.random.default_rng(0)
    M = rng.normal(size=(20, 3, 3))
    for method in ("polar", "cross"):
        R = orthonormalize(M, method=method)
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-10)
        np.testing.assert_allclose(np.einsum("nji,njk->nik", R, R), np.broadcast_to(np.eye(3), (20, 3, 3)), atol=1e-10)
    Rt = Rotation.random(5, random_state=0).as_matrix()
    np.testing.assert_allclose(orthonormalize(Rt * 1.7), Rt, atol=1e-12)
    with pytest.raises(ValueError):
        orthonormalize(M, method="gram")
