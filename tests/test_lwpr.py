"""LWPR: reproduction of the LWPR C library's examples, API and input checks.

Reference numbers: the LWPR 1.2.6 C library (Klanke and Vijayakumar; the
github.com/ipab-slmc/lwpr tree, unmodified) run under its examples' protocols
(``matlab/test_lwpr_2D.m``, ``example_c/cross.c``, ``matlab/test_lwpr_1D.m``) with
numpy ``default_rng(1..10)`` streams. Our data generation draws from the same streams in the same order,
so on this platform the per-seed numbers agree to every printed digit; the
range tests are the platform-independent acceptance criterion.
"""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.utils.estimator_checks import check_estimator

from lfd.policies import LWPR

EPOCHS = (1, 2, 5, 10, 20)

# notes Sec. 3: per epoch (test nMSE seed 1, n_RF seed 1, 10-seed mean, sd, min, max,
# n_RF 10-seed mean, min, max)
REF = {
    "cross2d": dict(
        nmse1=(0.1465, 0.1149, 0.0874, 0.0544, 0.0395),
        nrf1=(24, 29, 37, 40, 41),
        mean=(0.1383, 0.1101, 0.0673, 0.0459, 0.0351),
        sd=(0.0126, 0.0184, 0.0103, 0.0071, 0.0060),
        lo=(0.1155, 0.0847, 0.0506, 0.0356, 0.0269),
        hi=(0.1530, 0.1538, 0.0874, 0.0561, 0.0447),
        rf_mean=(23.3, 30.2, 35.8, 37.9, 40.4),
        rf_lo=(22, 29, 30, 34, 34),
        rf_hi=(26, 32, 39, 42, 44),
    ),
    "cross2d_c_example": dict(
        nmse1=(0.0600, 0.0527, 0.0399, 0.0311, 0.0248),
        nrf1=(46, 49, 53, 54, 56),
        mean=(0.0640, 0.0515, 0.0368, 0.0286, 0.0229),
        sd=(0.0066, 0.0037, 0.0031, 0.0023, 0.0021),
        rf_mean=(45.0, 48.5, 52.6, 54.6, 56.0),
        rf_lo=(42, 45, 48, 50, 51),
        rf_hi=(48, 53, 55, 58, 59),
    ),
    "1d_matlab_example": dict(
        nmse1=(0.0391, 0.0372, 0.0252, 0.0151, 0.0087),
        nrf1=(16, 19, 20, 20, 20),
        mean=(0.0858, 0.0776, 0.0364, 0.0270, 0.0188),
        sd=(0.0328, 0.0281, 0.0263, 0.0220, 0.0163),
        rf_mean=(16.1, 18.4, 20.6, 20.6, 20.6),
        rf_lo=(15, 17, 19, 19, 19),
        rf_hi=(17, 20, 23, 23, 23),
    ),
    "1d_library_defaults": dict(
        nmse1=(0.0371, 0.0333, 0.0127, 0.0086, 0.0064),
        nrf1=(17, 19, 26, 28, 29),
        mean=(0.0777, 0.0711, 0.0245, 0.0163, 0.0073),
        sd=(0.0265, 0.0290, 0.0185, 0.0169, 0.0021),
        rf_mean=(17.4, 19.7, 27.2, 28.9, 30.3),
        rf_lo=(16, 17, 25, 27, 28),
        rf_hi=(19, 21, 29, 30, 32),
    ),
}


def cross2d(X):
    x1, x2 = X[:, 0], X[:, 1]
    return np.maximum.reduce([np.exp(-10 * x1**2), np.exp(-50 * x2**2), 1.25 * np.exp(-5 * (x1**2 + x2**2))])


def f1d(x):
    return 5 + 10 * np.sin(7.8 * np.log(1 + x)) / (1 + 0.1 * x**2)


_g = np.arange(-1, 1.0001, 0.05)
_A, _B = np.meshgrid(_g, _g, indexing="ij")  # x1 is the outer loop
X_GRID = np.c_[_A.ravel(), _B.ravel()]
Y_GRID = cross2d(X_GRID)
X_LINE = np.linspace(0, 10, 500)[:, None]
Y_LINE = f1d(X_LINE[:, 0])


def run_example(bench, seed, n_epochs=20):
    """The library example protocols of the notes; returns [(nMSE, n_RF)] per epoch in EPOCHS."""
    rng = np.random.default_rng(seed)
    if bench == "cross2d":  # matlab/test_lwpr_2D.m
        X = rng.uniform(-1, 1, (500, 2))
        y = cross2d(X) + 0.1 * rng.standard_normal(500)
        model = LWPR(init_D=25, init_alpha=250, w_gen=0.2, diag_only=False, meta=True, meta_rate=250)
        Xt, Yt, cutoff = X_GRID, Y_GRID, 0.001
    elif bench == "cross2d_c_example":  # example_c/cross.c: fresh samples each epoch
        model = LWPR(init_D=50, init_alpha=250, w_gen=0.2)
        Xt, Yt, cutoff = X_GRID, Y_GRID, 0.001
    else:  # matlab/test_lwpr_1D.m, or every parameter at its default
        x = 10 * rng.uniform(0, 1, 500)
        y = f1d(x) + 0.1 * rng.standard_normal(500) * x
        X = x[:, None]
        if bench == "1d_matlab_example":
            model = LWPR(init_D=20, init_alpha=40, penalty=1e-4, diag_only=True, update_D=True, meta=False)
        else:
            model = LWPR()
        Xt, Yt, cutoff = X_LINE, Y_LINE, 0.0
    out = []
    for ep in range(1, n_epochs + 1):
        if bench == "cross2d_c_example":
            Xe = rng.uniform(-1, 1, (1000, 2))
            model.partial_fit(Xe, cross2d(Xe) + rng.uniform(-0.05, 0.05, 1000))
        else:
            p = rng.permutation(len(X))
            model.partial_fit(X[p], y[p])
        if ep in EPOCHS:
            nmse = np.mean((Yt - model.predict(Xt, cutoff=cutoff)) ** 2) / np.var(Yt)
            out.append((float(nmse), int(model.n_receptive_fields_[0])))
    return out


@pytest.fixture(scope="module")
def ten_seeds():
    """All four benchmarks, 20 epochs, seeds 1..10 (about 100 000 updates each for 2-D)."""
    return {b: np.array([run_example(b, s) for s in range(1, 11)]) for b in REF}


@pytest.mark.parametrize("bench", ["cross2d", "1d_matlab_example", "1d_library_defaults"])
def test_seed1_reproduces_library_digits(ten_seeds, bench):
    """Same random streams as the reference harness -> the library's own printed digits."""
    ref = REF[bench]
    got = ten_seeds[bench][0]
    np.testing.assert_allclose(got[:, 0], ref["nmse1"], atol=6e-5)
    np.testing.assert_array_equal(got[:, 1].astype(int), ref["nrf1"])


@pytest.mark.parametrize("bench", list(REF))
def test_ten_seed_statistics_match_library(ten_seeds, bench):
    """Mean test nMSE within 2 sd / sqrt(10) of the library's; RF counts in its ranges."""
    ref = REF[bench]
    a = ten_seeds[bench]
    nmse, nrf = a[:, :, 0], a[:, :, 1]
    for e in range(len(EPOCHS)):
        tol = 2 * ref["sd"][e] / np.sqrt(10)
        assert abs(nmse[:, e].mean() - ref["mean"][e]) <= tol, (bench, EPOCHS[e], nmse[:, e].mean())
        assert abs(nrf[:, e].mean() - ref["rf_mean"][e]) <= 1.5, (bench, EPOCHS[e], nrf[:, e].mean())
        assert ref["rf_lo"][e] - 1 <= nrf[:, e].min() and nrf[:, e].max() <= ref["rf_hi"][e] + 1
        if "lo" in ref:
            assert ref["lo"][e] - 0.005 <= nmse[:, e].min() and nmse[:, e].max() <= ref["hi"][e] + 0.005


def test_cross2d_fit_is_closer_to_the_function_than_its_training_targets(ten_seeds):
    """The cross2d training targets carry Gaussian noise of sd 0.1, mean square 0.01 about the function;
    a regression that learns the function and averages the noise out ends closer to it than that. So
    after 20 epochs every seed's mean square error on the noiseless test grid is below 0.01 (the
    library's 10-seed nMSE, 0.027-0.045, is 0.004-0.006 of it on this grid), and the 10-seed mean error
    falls from one reported epoch to the next, as the library's does."""
    nmse = ten_seeds["cross2d"][:, :, 0]
    mse = nmse * np.var(Y_GRID)  # nMSE is the test MSE over the test targets' variance
    assert np.all(mse[:, -1] < 0.1**2), mse[:, -1]
    assert np.all(np.diff(nmse.mean(0)) < 0), nmse.mean(0)


def test_pruning_never_fires_with_defaults_and_gaussian():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (400, 2))
    m = LWPR(n_epochs=3).fit(X, cross2d(X))
    assert m.n_pruned_[0] == 0


def test_pruning_with_low_w_prune():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (400, 2))
    m = LWPR(init_D=10, w_gen=0.2, w_prune=0.3, n_epochs=3).fit(X, cross2d(X))
    assert m.n_pruned_[0] > 0
    assert np.all(np.isfinite(m.predict(X)))


# ---------------------------------------------------------------- API


def _data1d(n=300, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 10, n)
    return x[:, None], f1d(x) + 0.1 * rng.standard_normal(n)


def test_fit_equals_partial_fit_epochs():
    X, y = _data1d()
    a = LWPR(n_epochs=3, shuffle=False).fit(X, y)
    b = LWPR()
    for _ in range(3):
        b.partial_fit(X, y)
    np.testing.assert_array_equal(a.predict(X_LINE), b.predict(X_LINE))
    assert b.n_updates_ == 3 * len(X)
    assert b.train_prediction_.shape == (len(X),)


def test_fit_resets_and_is_deterministic():
    X, y = _data1d()
    m = LWPR(n_epochs=4, random_state=5)
    p1 = m.fit(X, y).predict(X_LINE)
    p2 = m.fit(X, y).predict(X_LINE)
    np.testing.assert_array_equal(p1, p2)
    p3 = LWPR(n_epochs=4, random_state=6).fit(X, y).predict(X_LINE)
    assert not np.array_equal(p1, p3)  # the permutations depend on random_state


def test_fit_learns_1d():
    X, y = _data1d(500)
    m = LWPR(init_D=20, init_alpha=40, penalty=1e-4).fit(X, y)
    nmse = np.mean((m.predict(X_LINE) - Y_LINE) ** 2) / Y_LINE.var()
    assert nmse < 0.05


def test_multi_output_is_independent_per_output():
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (300, 2))
    Y = np.c_[cross2d(X), np.sin(3 * X[:, 0]) * X[:, 1]]
    m = LWPR(n_epochs=3, w_gen=0.2).fit(X, Y)
    assert m.n_receptive_fields_.shape == (2,)
    P = m.predict(X_GRID)
    assert P.shape == (len(X_GRID), 2)
    for d in range(2):
        md = LWPR(n_epochs=3, w_gen=0.2).fit(X, Y[:, d])
        np.testing.assert_allclose(P[:, d], md.predict(X_GRID), rtol=0, atol=1e-12)
        assert md.n_receptive_fields_[0] == m.n_receptive_fields_[d]


def test_confidence():
    X, y = _data1d(500)
    m = LWPR(init_D=20, init_alpha=40, penalty=1e-4).fit(X, y)
    yp, conf = m.predict(X_LINE, return_conf=True)
    np.testing.assert_array_equal(yp, m.predict(X_LINE))
    assert np.all(conf > 0) and np.all(np.isfinite(conf))
    y2, c2 = m.predict_conf(np.array([[1e3]]), cutoff=0.001)  # nothing covers x = 1000
    assert y2[0] == 0.0 and c2[0] == 1e20
    # the bound reflects the disagreement of the local models: it is larger where
    # the target oscillates fast (x < 2) than on the smooth tail (x > 8)
    assert conf[X_LINE[:, 0] < 2].mean() > conf[X_LINE[:, 0] > 8].mean()


def test_normalisation():
    X, y = _data1d()
    a = LWPR(n_epochs=2, norm_in=2.0, init_D=25.0).fit(X, y)
    b = LWPR(n_epochs=2, init_D=25.0).fit(X / 2.0, y)
    np.testing.assert_allclose(a.predict(X_LINE), b.predict(X_LINE / 2.0), rtol=1e-12, atol=1e-12)
    c = LWPR(n_epochs=2, norm_out=4.0).fit(X, 4.0 * y)
    d = LWPR(n_epochs=2).fit(X, y)
    np.testing.assert_allclose(c.predict(X_LINE), 4.0 * d.predict(X_LINE), rtol=1e-9, atol=1e-9)


def test_bisquare_kernel_and_projection_growth():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (400, 3))
    y = np.sin(2 * X[:, 0]) + X[:, 1] * X[:, 2]
    m = LWPR(kernel="bisquare", init_D=4.0, w_gen=0.3, n_epochs=5).fit(X, y)
    assert np.all(np.isfinite(m.predict(X)))
    rf = m.receptive_fields()
    assert rf["n_reg"].min() >= 2 and rf["n_reg"].max() <= 3
    g = LWPR(init_D=4.0, w_gen=0.3, n_epochs=10).fit(X, y)
    assert g.score(X, y) > 0.8


def test_scalar_init_alpha_fills_all_elements_like_the_library():
    X, y = _data1d(50)
    m = LWPR(init_alpha=7.0, diag_only=False, n_epochs=1).fit(np.c_[X, X[::-1]], y)
    a = m.receptive_fields()["alpha"][0]
    np.testing.assert_array_equal(a, np.full((2, 2), 7.0))


@pytest.mark.parametrize(
    "params, match",
    [
        (dict(init_D=-1.0), "init_D"),
        (dict(init_D=[[1.0, 2.0], [0.0, 1.0]]), "init_D"),
        (dict(init_D=[[1.0, 2.0], [2.0, 1.0]]), "init_D"),
        (dict(init_alpha=0.0), "init_alpha"),
        (dict(w_gen=0.0), "w_gen"),
        (dict(w_gen=1.0), "w_gen"),
        (dict(w_gen=1.5), "w_gen"),
        (dict(w_prune=0.0), "w_prune"),
        (dict(penalty=-1e-3), "penalty"),
        (dict(init_lambda=1.2), "init_lambda"),
        (dict(final_lambda=0.0), "final_lambda"),
        (dict(tau_lambda=-0.1), "tau_lambda"),
        (dict(meta_rate=0.0), "meta_rate"),
        (dict(init_S2=0.0), "init_S2"),
        (dict(add_threshold=2.0), "add_threshold"),
        (dict(kernel="box"), "kernel"),
        (dict(n_epochs=0), "n_epochs"),
        (dict(norm_in=0.0), "norm_in"),
        (dict(norm_out=-1.0), "norm_out"),
        (dict(cutoff=-0.1), "cutoff"),
        (dict(w_gen=float("nan")), "w_gen"),
    ],
)
def test_bad_parameters(params, match):
    X = np.random.default_rng(0).uniform(-1, 1, (20, 2))
    with pytest.raises(ValueError, match=match):
        LWPR(**params).fit(X, X[:, 0])


def test_bad_inputs():
    X, y = _data1d(50)
    m = LWPR(n_epochs=1).fit(X, y)
    with pytest.raises(ValueError, match="features"):
        m.predict(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="features"):
        m.partial_fit(np.zeros((3, 2)), np.zeros(3))
    with pytest.raises(ValueError, match="NaN|infinity"):
        LWPR().fit(np.array([[0.0], [np.nan]]), np.zeros(2))
    with pytest.raises(ValueError, match="NaN|infinity"):
        m.predict(np.array([[np.nan]]))
    with pytest.raises(ValueError, match="cutoff"):
        m.predict(X, cutoff=-1)


# ---------------------------------------------------------------- scikit-learn


def test_check_estimator_unit_scale_metric():
    """init_D = 1 suits check_estimator's standardised 10-D data: every check passes."""
    check_estimator(LWPR(init_D=1.0))


def test_check_estimator_library_defaults():
    """The library defaults pass too; the score check is off through the ``poor_score`` tag
    (see LWPR.__sklearn_tags__ and tests/test_estimators.py)."""
    check_estimator(LWPR())
