"""TPS-RPM on clouds with different point counts, and its invariances.

The truth in every test is an analytic warp of an analytic curve or surface, so
the errors are measured against independent facts, not against earlier runs.
"""

from __future__ import annotations

import numpy as np
import pytest

from lfd.registration import sinkhorn, tps_rpm


# ------------------------------------------------------------------ objects
def _rope_param(n, offset=0.0):
    """Curve parameter of ``n`` points evenly spaced in arclength (``offset``: shifted samples)."""
    u = np.linspace(0.0, 1.0, 20001)
    xy = np.c_[u, 0.18 * np.sin(2 * np.pi * u)]
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
    t = (np.arange(n) + offset) / (n - 1 + 2 * offset) if offset else np.linspace(0, 1, n)
    return np.interp(t * s[-1], s, u)


def _rope(u):
    """S-shaped rope centre line of 1.3 m on a table (m)."""
    L = 1.3 / 1.27  # the S-curve's arclength for unit width is ~1.27
    return np.c_[L * (u - 0.5) + 0.6, 0.18 * L * np.sin(2 * np.pi * u), 0.005 + 0.002 * np.sin(6 * np.pi * u)]


def _towel(uv):
    """68 x 42 cm sheet with a few smooth bumps (m)."""
    u, v = uv[:, 0], uv[:, 1]
    z = (
        0.003
        + 0.01 * np.exp(-((u - 0.1) ** 2 + (v + 0.05) ** 2) / 0.01)
        + 0.003 * np.sin(2 * np.pi * u / 0.17 + 1.3 * v)
    )
    return np.c_[u + 0.6, v, z]


def _grid(nu, nv):
    U, V = np.meshgrid(np.linspace(-0.34, 0.34, nu), np.linspace(-0.21, 0.21, nv))
    return np.c_[U.ravel(), V.ravel()]


def _bend_scale(c, s=160 / 130, R=0.6):
    """Scale the plane by ``s`` about ``c``, then bend the x axis into an arc of radius R."""

    def warp(p):
        q = (p - c) * [s, s, 1.0]
        th = q[:, 0] / R
        rho = R - q[:, 1]
        return np.c_[rho * np.sin(th), R - rho * np.cos(th), q[:, 2]] + c

    return warp


def _surface_distance(points, dense):
    from scipy.spatial import cKDTree

    return cKDTree(dense).query(points)[0]


# -------------------------------------------------------------- resampling
@pytest.mark.parametrize("m", [100, 400])  # 0.5x and 2x the source's 200 points
def test_rope_resampled_to_other_point_counts(m):
    src = _rope(_rope_param(200))
    c = src.mean(0)
    warp = _bend_scale(c)
    tgt = warp(_rope(_rope_param(m, offset=0.37)))  # other places along the rope, no 1-to-1 pairs
    tgt = tgt[np.random.default_rng(m).permutation(m)]
    res = tps_rpm(src, tgt)
    fx = res.forward(src)
    err = np.linalg.norm(fx - warp(src), axis=1)
    # one source point spacing is 6.5 mm; without the count balance the warp slid by 40-50 mm here
    assert err.mean() < 0.010, err.mean()
    dense = warp(_rope(np.linspace(0, 1, 20001)))
    assert _surface_distance(fx, dense).mean() < 0.001
    # length is preserved up to the known scale: the warped rope is 1.3 m * 160/130 long
    length = np.sum(np.linalg.norm(np.diff(fx, axis=0), axis=1))
    assert abs(length - 1.6) < 0.02, length


@pytest.mark.parametrize("shape", [(18, 11), (35, 23)])  # 198 and 805 points against 400
def test_towel_resampled_to_other_point_counts(shape):
    src = _towel(_grid(25, 16))
    A = np.diag([76 / 68, 45 / 42, 1.0])
    c = src.mean(0)
    tgt = (_towel(_grid(*shape)) - c) @ A + c
    tgt = tgt[np.random.default_rng(len(tgt)).permutation(len(tgt))]
    res = tps_rpm(src, tgt)
    fx = res.forward(src)
    err = np.linalg.norm(fx - ((src - c) @ A + c), axis=1)
    # grid spacings 2.8 cm (source) and 4.0 / 2.0 cm (target); without the count balance and rad_floor
    # and with the density prior's ratio 1.5 and power 4, the mean error is 21 / 12 mm
    assert err.mean() < 0.010, err.mean()
    # the in-plane scale is recovered (the warp is affine): Jacobian at interior points
    J = res.forward.jacobian(src[(np.abs(src[:, 0] - 0.6) < 0.2) & (np.abs(src[:, 1]) < 0.12)])
    np.testing.assert_allclose(np.mean(J[:, :2, :2], axis=0), A[:2, :2], atol=0.03)
    dense = (_towel(_grid(341, 211)) - c) @ A + c
    assert _surface_distance(fx, dense).mean() < 0.002


def test_count_balance_is_what_fixes_the_rope():
    """The 2x rope without the point-count balance is the failure mode (partial matching)."""
    src = _rope(_rope_param(200))
    warp = _bend_scale(src.mean(0))
    tgt = warp(_rope(_rope_param(400, offset=0.37)))
    e_on = np.linalg.norm(tps_rpm(src, tgt).forward(src) - warp(src), axis=1).mean()
    e_off = np.linalg.norm(tps_rpm(src, tgt, balance_counts=False).forward(src) - warp(src), axis=1).mean()
    assert e_on < 0.010 and e_off > 3 * e_on, (e_on, e_off)


# -------------------------------------------------------------- properties
def test_affine_map_of_a_towel_is_reproduced():
    src = _towel(_grid(25, 16))
    th = 0.1  # from ~0.2 rad on, the regular grid aliases by one lattice step (a known limit)
    A = np.array(
        [[1.1 * np.cos(th), 1.1 * np.sin(th), 0.0], [-0.95 * np.sin(th), 0.95 * np.cos(th), 0.0], [0.0, 0.0, 1.0]]
    )
    b = np.array([0.05, -0.03, 0.0])
    tgt = src @ A + b
    res = tps_rpm(src, tgt[np.random.default_rng(0).permutation(len(tgt))])
    np.testing.assert_allclose(res.forward(src), tgt, atol=5e-4)
    q = src[::37] + [0.0, 0.0, 0.02]
    np.testing.assert_allclose(res.forward.jacobian(q), np.broadcast_to(A.T, (len(q), 3, 3)), atol=5e-3)


def test_permutation_invariance_with_different_counts():
    rng = np.random.default_rng(7)
    src = _rope(_rope_param(150))
    tgt = _bend_scale(src.mean(0), s=1.1)(_rope(_rope_param(230, offset=0.2))) + rng.normal(0, 0.001, (230, 3))
    perm = rng.permutation(len(tgt))
    a = tps_rpm(src, tgt)
    b = tps_rpm(src, tgt[perm])
    q = src[::9] + [0, 0, 0.03]
    np.testing.assert_allclose(a.forward(q), b.forward(q), atol=1e-7)
    np.testing.assert_allclose(a.forward.jacobian(q), b.forward.jacobian(q), atol=1e-5)
    np.testing.assert_allclose(a.correspondence[:, perm], b.correspondence, atol=1e-7)
    # source order too (the backward warp's centres are the target points)
    ps = rng.permutation(len(src))
    c = tps_rpm(src[ps], tgt)
    np.testing.assert_allclose(c.forward(q), a.forward(q), atol=1e-7)


def test_jacobian_matches_finite_differences_after_resampled_fit():
    src = _towel(_grid(25, 16))
    warp = _bend_scale(src.mean(0), s=1.05, R=0.9)
    f = tps_rpm(src, warp(_towel(_grid(35, 23)))).forward
    q = src[5::41] + [0.003, -0.002, 0.02]  # off the kernel centres
    h = 1e-6
    fd = np.stack([(f(q + h * e) - f(q - h * e)) / (2 * h) for e in np.eye(3)], axis=2)
    np.testing.assert_allclose(f.jacobian(q), fd, atol=1e-6)


def test_sinkhorn_masses():
    """At convergence P = diag(a) aff diag(b) with a_i (sum_j aff_ij b_j + p) = row_mass and
    b_j (sum_i a_i aff_ij + p) = col_mass, i.e. a_i = (row_mass - r_i) / p, b_j = (col_mass - c_j) / p."""
    rng = np.random.default_rng(1)
    aff = rng.uniform(0, 1, (20, 50)) ** 4
    p = 0.1
    for rm, cm in ((1.0, 0.4), (0.5, 1.0), (1.0, 1.0)):
        P = sinkhorn(aff, p, 500, row_mass=rm, col_mass=cm)
        r, c = P.sum(1), P.sum(0)
        assert np.all(r < rm) and np.all(c < cm)
        a, b = (rm - r) / p, (cm - c) / p
        np.testing.assert_allclose(P, a[:, None] * aff * b[None, :], rtol=1e-8)
    with pytest.raises(ValueError, match="row_mass"):
        sinkhorn(aff, p, 10, row_mass=0.0)


# ------------------------------------------------------------------ presets
def test_presets():
    from lfd.registration import PRESETS

    assert set(PRESETS) >= {"default", "accurate"}
    src = _rope(_rope_param(120))
    tgt = _bend_scale(src.mean(0), s=1.1)(src) + np.random.default_rng(3).normal(0, 0.001, src.shape)
    q = src[::11] + [0, 0, 0.03]
    base = tps_rpm(src, tgt).forward
    np.testing.assert_array_equal(tps_rpm(src, tgt, preset="default").forward(q), base(q))
    acc = tps_rpm(src, tgt, preset="accurate").forward
    np.testing.assert_allclose(acc(q), tps_rpm(src, tgt, **PRESETS["accurate"]).forward(q), atol=1e-12)
    # an argument set to a non-default value wins over the preset
    mine = (1e-3, 1e-3, 0.01)
    np.testing.assert_array_equal(
        tps_rpm(src, tgt, preset="accurate", rot_reg=mine).forward(q),
        tps_rpm(src, tgt, rot_reg=mine, reg_final=3e-3).forward(q),
    )
    # the noisy 2 mm-high rope does not determine the vertical scale: the default keeps B_zz at 1
    # (the true warp does not change heights), the free row of 'accurate' shrinks it
    assert abs(base.lin_[2, 2] - 1.0) < 0.02
    assert abs(acc.lin_[2, 2] - 1.0) > abs(base.lin_[2, 2] - 1.0)
    with pytest.raises(ValueError, match="preset"):
        tps_rpm(src, tgt, preset="fastest")
