"""Force policies LR, LWR, GWDL (paper 000 Sec. III): scikit-learn API, laws, bad input.

LWPR has its own module, tests/test_lwpr.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.utils.estimator_checks import check_estimator

from lfd.policies import GWDL, LR, LWPR, LWR

# ---------------------------------------------------------------- scikit-learn


def test_check_estimator_lr():
    check_estimator(LR())


def test_check_estimator_lwr():
    check_estimator(LWR())


def test_public_names():
    import lfd.policies as p

    assert set(p.__all__) >= {"LR", "LWR", "LWPR", "GWDL"}
    assert hasattr(LWPR, "partial_fit")


# ---------------------------------------------------------------- LWR


def _smooth_data(n=400, d=3, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, d)) * np.array([0.05, 0.2, 3.0])[:d]  # m, m/s, m/s^2 scales
    y = 10 * X[:, 0] + np.sin(8 * X[:, 1]) + 0.2 * X[:, 2] ** 2
    return X, y


def test_lwr_tends_to_global_lr_as_bandwidth_grows():
    X, y = _smooth_data()
    Q = _smooth_data(50, seed=1)[0] * 1.3
    lr = LR().fit(X, y).predict(Q)
    errs = [np.abs(LWR(bandwidth=b).fit(X, y).predict(Q) - lr).max() for b in (1.0, 10.0, 100.0, 1e4)]
    assert errs[-1] < 1e-5
    assert errs[0] > errs[1] > errs[2] > errs[3]


def test_lwr_beats_lr_on_a_nonlinear_law():
    X, y = _smooth_data(800)
    Q, yq = _smooth_data(200, seed=2)
    e_lwr = np.mean((LWR(bandwidth=0.2).fit(X, y).predict(Q) - yq) ** 2)
    e_lr = np.mean((LR().fit(X, y).predict(Q) - yq) ** 2)
    assert e_lwr < 0.1 * e_lr


def test_lwr_reproduces_a_linear_law_at_any_bandwidth():
    X, _ = _smooth_data(400)
    y = X @ np.array([3.0, -2.0, 0.5]) + 1.0
    Q = _smooth_data(30, seed=3)[0]
    for b in (0.3, 1.0, 5.0):  # (much smaller: one row dominates, the local fit is degenerate)
        np.testing.assert_allclose(
            LWR(bandwidth=b, ridge=0.0).fit(X, y).predict(Q), Q @ np.array([3.0, -2.0, 0.5]) + 1.0, atol=1e-6
        )


def test_lwr_per_dim_bandwidth_chunks_and_multi_output():
    X, y = _smooth_data(300)
    Y = np.c_[y, -2 * y + X[:, 0]]
    Q = _smooth_data(77, seed=4)[0]
    m = LWR(bandwidth=[0.3, 0.2, 1.0]).fit(X, Y)
    P = m.predict(Q)
    assert P.shape == (77, 2)
    np.testing.assert_allclose(
        P, LWR(bandwidth=[0.3, 0.2, 1.0], chunk_size=5).fit(X, Y).predict(Q), rtol=1e-10, atol=1e-10
    )
    np.testing.assert_allclose(
        P[:, 1], LWR(bandwidth=[0.3, 0.2, 1.0]).fit(X, Y[:, 1]).predict(Q), rtol=1e-10, atol=1e-10
    )
    far = m.predict(np.array([[10.0, 10.0, 100.0]]))  # far from all data: still finite
    assert np.all(np.isfinite(far))


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.05, 5.0))
def test_lwr_is_invariant_to_training_row_order(seed, bw):
    X, y = _smooth_data(60, seed=seed)
    perm = np.random.default_rng(seed).permutation(60)
    Q = X[:7] + 0.01
    np.testing.assert_allclose(
        LWR(bandwidth=bw).fit(X, y).predict(Q), LWR(bandwidth=bw).fit(X[perm], y[perm]).predict(Q), rtol=1e-7, atol=1e-7
    )


@pytest.mark.parametrize("bw", [0.0, -1.0, [1.0, 2.0], float("nan")])
def test_lwr_bad_bandwidth(bw):
    X, y = _smooth_data(20)
    with pytest.raises(ValueError, match="bandwidth"):
        LWR(bandwidth=bw).fit(X, y)


def test_lwr_bad_inputs():
    X, y = _smooth_data(20)
    with pytest.raises(ValueError, match="ridge"):
        LWR(ridge=-1.0).fit(X, y)
    m = LWR().fit(X, y)
    with pytest.raises(ValueError, match="3 features"):
        m.predict(X[:, :2])
    with pytest.raises(ValueError, match="NaN"):
        m.predict(np.full((1, 3), np.nan))
    Xn = X.copy()
    Xn[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        LWR().fit(Xn, y)


def test_lwr_speed_15000_by_5000():
    """The issue's size runs in seconds (generous bound for a shared 2-core machine)."""
    import time

    rng = np.random.default_rng(0)
    X = rng.standard_normal((15000, 5))
    y = np.sin(X).sum(axis=1)
    Q = rng.standard_normal((5000, 5))
    t0 = time.process_time()
    p = LWR(bandwidth=0.3).fit(X, y).predict(Q)
    assert time.process_time() - t0 < 30.0
    assert np.sqrt(np.mean((p - np.sin(Q).sum(axis=1)) ** 2)) < 0.2


# ---------------------------------------------------------------- GWDL


def _demos(K=3, N=40, D=3, seed=0):
    """K time-aligned demos of N steps with generic (non-collinear) inputs."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, N)
    base = np.c_[np.sin(2 * t), np.cos(3 * t), t**2][:, :D]
    S = np.stack([base * (1 + 0.3 * k) + 0.05 * rng.standard_normal((N, D)) for k in range(K)])
    return S.reshape(K * N, D), np.repeat(np.arange(K), N)


def test_gwdl_order1_reproduces_a_linear_law():
    X, g = _demos()
    a, b = np.array([2.0, -1.0, 0.5]), 3.0
    y = X @ a + b
    m = GWDL(order=1).fit(X, y, groups=g)
    np.testing.assert_allclose(m.w_, np.r_[a, b], atol=1e-10)
    np.testing.assert_allclose(m.dw_[0, :-1], a, atol=1e-10)  # Delta w_1 slopes = the law
    Q = X * 1.4 - 0.2  # far outside the demonstrations
    np.testing.assert_allclose(m.predict(Q), Q @ a + b, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 5), st.integers(1, 4))
def test_gwdl_order1_linear_law_property(seed, K, D):
    rng = np.random.default_rng(seed)
    X, g = _demos(K=K, N=15, D=min(D, 3), seed=seed)
    a = rng.normal(size=X.shape[1])
    b = rng.normal()
    m = GWDL(order=1).fit(X, X @ a + b, groups=g)
    Q = rng.normal(size=(10, X.shape[1]))
    np.testing.assert_allclose(m.predict(Q), Q @ a + b, rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_gwdl_on_the_average_plan_equals_lr(order):
    X, g = _demos()
    y = np.sin(3 * X[:, 0]) + X[:, 1] * X[:, 2] + 0.1 * np.random.default_rng(1).standard_normal(len(X))
    m = GWDL(order=order).fit(X, y, groups=g)
    lr = LR().fit(X, y)
    np.testing.assert_allclose(m.predict(m.s_av_), lr.predict(m.s_av_), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(m.nearest_average_point(m.s_av_), np.arange(len(m.s_av_)))


def test_gwdl_average_plan_and_pair_dataset():
    X, g = _demos(K=4, N=10)
    y = X[:, 0] ** 2
    m = GWDL(order=2).fit(X, y, groups=g)
    np.testing.assert_allclose(m.s_av_, X.reshape(4, 10, -1).mean(axis=0))  # eq. (10)
    assert m.n_demos_ == 4 and m.n_steps_ == 10
    assert m.dw_.shape == (2, X.shape[1] + 1)
    # eqs. (8)-(9) by hand for r = 2: every ordered pair, element-wise squares
    S, F = X.reshape(4, 10, -1), y.reshape(4, 10)
    dS = np.concatenate([(S[i] - S[j]) ** 2 for i in range(4) for j in range(4) if i != j])
    dF = np.concatenate([(F[i] - F[j]) ** 2 for i in range(4) for j in range(4) if i != j])
    np.testing.assert_allclose(m.dw_[1], LR().fit(dS, dF).w_, rtol=1e-10, atol=1e-12)


def test_gwdl_intercept_of_delta_w_never_enters_prediction():
    X, g = _demos()
    y = np.exp(X[:, 0]) + X[:, 2]
    m = GWDL(order=3).fit(X, y, groups=g)
    Q = X[::7] * 1.1
    p = m.predict(Q)
    m.dw_[:, -1] = 1e6  # h_r of the last entry, (1 - 1)^r, is 0
    np.testing.assert_array_equal(m.predict(Q), p)


def test_gwdl_eq14_by_hand():
    X, g = _demos()
    y = np.exp(X[:, 0]) + X[:, 1] ** 3
    m = GWDL(order=3).fit(X, y, groups=g)
    q = X[5] * 0.9 + 0.01
    j = np.argmin(np.linalg.norm(m.s_av_ - q, axis=1))  # eq. (12)
    s_min = np.r_[m.s_av_[j], 1.0]
    sq = np.r_[q, 1.0]
    f = m.w_ @ s_min + sum(m.dw_[r - 1] @ (sq - s_min) ** r for r in (1, 2, 3))  # eq. (14)
    np.testing.assert_allclose(m.predict(q[None]), [f], rtol=1e-12)


def test_gwdl_groups_labels_and_row_order():
    X, g = _demos()
    y = np.sin(X[:, 0]) + X[:, 1]
    ref = GWDL(order=2).fit(X, y, groups=g)
    labels = np.array(["c", "a", "b"])[g]
    # rows interleaved step by step (demo 2, 0, 1, 2, 0, 1, ...): each demo keeps its time order
    N = len(X) // 3
    perm = np.array([k * N + i for i in range(N) for k in (2, 0, 1)])
    m = GWDL(order=2).fit(X[perm], y[perm], groups=labels[perm])
    Q = X[::5] * 1.05
    np.testing.assert_allclose(m.predict(Q), ref.predict(Q), rtol=1e-10, atol=1e-12)


def test_gwdl_variants():
    X, g = _demos()
    y = np.sin(3 * X[:, 0]) + X[:, 1] ** 2
    lit = GWDL(order=2).fit(X, y, groups=g)
    noi = GWDL(order=2, diff_intercept=False).fit(X, y, groups=g)
    assert np.all(noi.dw_[:, -1] == 0.0)
    assert not np.allclose(noi.dw_[1], lit.dw_[1])  # even order: the intercept matters in fit
    np.testing.assert_allclose(noi.dw_[0], lit.dw_[0], atol=1e-10)  # odd order: symmetric D_1
    # eq. (12) plain Euclidean by default; the variant divides by the inputs' std
    Xs = X * np.array([1.0, 1.0, 100.0])
    plain = GWDL(standardize_distance=False).fit(Xs, y, groups=g)
    std = GWDL(standardize_distance=True).fit(Xs, y, groups=g)
    Q = Xs[::3] + np.random.default_rng(2).normal(size=(len(Xs[::3]), 3)) * np.array([0.3, 0.3, 30.0])
    d_plain = np.linalg.norm(Q[:, None] - plain.s_av_[None], axis=2)
    d_std = np.linalg.norm((Q[:, None] - std.s_av_[None]) / Xs.std(axis=0), axis=2)
    np.testing.assert_array_equal(plain.nearest_average_point(Q), d_plain.argmin(axis=1))
    np.testing.assert_array_equal(std.nearest_average_point(Q), d_std.argmin(axis=1))
    assert np.any(d_plain.argmin(axis=1) != d_std.argmin(axis=1))


def test_gwdl_multi_output():
    X, g = _demos()
    Y = np.c_[np.sin(X[:, 0]), X[:, 1] * X[:, 2]]
    m = GWDL(order=2).fit(X, Y, groups=g)
    Q = X[::3] * 1.2
    P = m.predict(Q)
    assert P.shape == (len(Q), 2)
    for d in range(2):
        np.testing.assert_allclose(P[:, d], GWDL(order=2).fit(X, Y[:, d], groups=g).predict(Q), rtol=1e-10, atol=1e-12)


def test_gwdl_bad_input():
    X, g = _demos()
    y = X[:, 0]
    with pytest.raises(ValueError, match="groups"):
        GWDL().fit(X, y)
    with pytest.raises(ValueError, match="equal length"):
        GWDL().fit(X[:-1], y[:-1], groups=g[:-1])
    with pytest.raises(ValueError, match="at least 2"):
        GWDL().fit(X, y, groups=np.zeros(len(X)))
    with pytest.raises(ValueError, match="groups"):
        GWDL().fit(X, y, groups=g[:-3])
    for order in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="order"):
            GWDL(order=order).fit(X, y, groups=g)
    Xn = X.copy()
    Xn[4, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        GWDL().fit(Xn, y, groups=g)
    m = GWDL().fit(X, y, groups=g)
    with pytest.raises(ValueError, match="3 features"):
        m.predict(X[:, :2])
    with pytest.raises(ValueError, match="NaN"):
        m.predict(np.full((2, 3), np.nan))
