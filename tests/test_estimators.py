"""The force policies as scikit-learn estimators: check_estimator, parameter constraints,
``norm_in="auto"`` resolved in ``fit``, ``random_state``, and the LODO model selection through
``GridSearchCV(cv=LeaveOneGroupOut())`` giving the numbers of the hand-written loop it replaced."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.datasets import make_regression
from sklearn.exceptions import FitFailedWarning
from sklearn.preprocessing import StandardScaler
from sklearn.utils._param_validation import InvalidParameterError
from sklearn.utils.estimator_checks import check_estimator
from sklearn.utils.validation import has_fit_parameter

from lfd.experiments.sculpt import fit_kwargs, make_policy, stack_training_data
from lfd.experiments.sculpt_generalize import fit_direction, lodo_select
from lfd.policies import GWDL, LR, LWPR, LWR


@pytest.mark.parametrize("est", [LR(), LWR(), LWPR(norm_in="auto")], ids=["LR", "LWR", "LWPR-auto"])
def test_check_estimator(est):
    check_estimator(est)


def test_lwpr_scores_on_check_estimators_data_with_a_unit_metric():
    """What check_regressors_train asserts, which LWPR's poor_score tag turns off for the
    library defaults: with init_D = 1 LWPR does fit standardised 10-D data (R^2 > 0.5)."""
    X, y = make_regression(n_samples=200, n_features=10, n_informative=1, bias=5.0, noise=20, random_state=42)
    X = StandardScaler().fit_transform(X)
    y = (y - y.mean()) / y.std()
    assert LWPR(init_D=1.0, norm_in="auto").fit(X, y).score(X, y) > 0.5
    assert LWPR(init_D=1.0).fit(X, y).score(X, y) > 0.5


def _channels(K=4, T=60, seed=0):
    """Aligned sculpting-like channels (K, T, 2) with inputs on very different scales."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, T)
    amp = 1 + 0.2 * rng.standard_normal((K, 1, 1))
    x = amp * np.stack([0.01 * np.sin(np.pi * t), 0.03 * t], axis=-1)[None]
    xd = np.gradient(x, t, axis=1)
    xdd = np.gradient(xd, t, axis=1)
    f = 2000 * x + 30 * xd + 0.5 * np.sin(40 * x) + 0.05 * rng.standard_normal((K, T, 2))
    return {"x_m": x, "xd_m_s": xd, "xdd_m_s2": xdd, "f_N": f}


def test_lwpr_auto_normalisation_is_the_training_spread():
    """``norm_in/norm_out="auto"``: the numbers of the explicit std (what the stage used to pass)."""
    X, y, _ = stack_training_data(_channels(), "parallel")
    X[:, 4] = 0.0  # a constant input gets 1
    s_in = np.std(X, axis=0)
    s_in = np.where(s_in > 0, s_in, 1.0)
    s_out = float(np.std(y))
    kw = dict(n_epochs=2, init_D=25.0, w_gen=0.2)
    auto = LWPR(norm_in="auto", norm_out="auto", **kw).fit(X, y)
    explicit = LWPR(norm_in=s_in, norm_out=s_out, **kw).fit(X, y)
    assert s_in[4] == 1.0
    np.testing.assert_array_equal(auto.norm_in_, s_in)
    np.testing.assert_array_equal(auto.norm_out_, [s_out])
    np.testing.assert_array_equal(auto.predict(X), explicit.predict(X))
    assert auto.norm_in == "auto"  # fit does not overwrite the parameter
    # partial_fit resolves "auto" on its first call's rows and keeps it
    inc = LWPR(norm_in="auto", **kw).partial_fit(X, y)
    np.testing.assert_array_equal(inc.norm_in_, s_in)
    inc.partial_fit(X[:10] * 10, y[:10])
    np.testing.assert_array_equal(inc.norm_in_, s_in)


@pytest.mark.parametrize(
    "est, match",
    [
        (LWPR(norm_in="std"), "norm_in"),
        (LWPR(norm_out=-1.0), "norm_out"),
        (LWPR(random_state=-1), "random_state"),
        (LWPR(n_epochs=2.5), "n_epochs"),
        (LWR(chunk_size=0), "chunk_size"),
        (LWR(bandwidth="wide"), "bandwidth"),
        (LR(ridge=np.inf), "ridge"),
        (LR(fit_intercept="yes"), "fit_intercept"),
        (GWDL(order=0), "order"),
        (GWDL(ridge=-1.0), "ridge"),
    ],
)
def test_parameter_constraints_name_the_parameter(est, match):
    X = np.random.default_rng(0).uniform(-1, 1, (30, 3))
    kw = {"groups": np.repeat([0, 1, 2], 10)} if isinstance(est, GWDL) else {}
    with pytest.raises(InvalidParameterError, match=match):
        est.fit(X, X[:, 0], **kw)
    assert issubclass(InvalidParameterError, ValueError)


def test_lr_sample_weight_is_validated():
    X = np.arange(10.0)[:, None]
    with pytest.raises(ValueError, match="[Nn]egative"):
        LR().fit(X, X[:, 0], sample_weight=-np.ones(10))
    with pytest.raises(ValueError, match="NaN|infinity"):
        LR().fit(X, X[:, 0], sample_weight=np.r_[np.nan, np.ones(9)])
    with pytest.raises(ValueError, match="non-zero"):
        LR().fit(X, X[:, 0], sample_weight=np.zeros(10))


def test_wrong_width_query_says_what_the_inputs_are():
    X = np.random.default_rng(0).uniform(-1, 1, (30, 3))
    for est in (LR(), LWR(), LWPR(n_epochs=1)):
        est.fit(X, X[:, 0])
        with pytest.raises(ValueError, match="3 features as input; pass the same policy inputs"):
            est.predict(X[:, :2])


def test_make_policy_maps_the_config_seed_to_random_state():
    est = make_policy("lwpr", {"seed": 3, "norm_in": "auto"})
    assert est.random_state == 3 and "seed" not in est.get_params()
    assert make_policy("lwpr", {}).random_state == 0
    with pytest.raises(ValueError, match="seed"):
        make_policy("lwpr", {"seed": 1, "random_state": 2})
    with pytest.raises(ValueError, match="unknown method"):
        make_policy("svm")


def test_groups_go_to_the_policies_that_take_them():
    assert has_fit_parameter(GWDL(), "groups") and not has_fit_parameter(LWPR(), "groups")
    g = np.arange(4)
    assert fit_kwargs(GWDL(), g) == {"groups": g} and fit_kwargs(LR(), g) == {}


def _lodo_by_hand(method, params, grid, channels, direction):
    """The leave-one-demo-out loop lodo_select had before GridSearchCV (the reference)."""
    import itertools

    X, y, groups = stack_training_data(channels, direction)
    keys = sorted(grid)
    rows = []
    for values in itertools.product(*(grid[k] for k in keys)):
        cand = {**params, **dict(zip(keys, values))}
        errs = []
        for k in range(int(groups.max()) + 1):
            tr, te = groups != k, groups == k
            g = np.searchsorted(np.unique(groups[tr]), groups[tr])
            est = fit_direction(method, cand, X[tr], y[tr], g)
            errs.append(float(np.mean((np.asarray(est.predict(X[te])) - y[te]) ** 2)))
        rows.append((*values, float(np.mean(errs))))
    return rows


@pytest.mark.parametrize(
    "method, params, grid",
    [
        ("lr", {}, {"ridge": [0.0, 1e-3]}),
        ("lwr", {"ridge": 1e-8}, {"bandwidth": [0.2, 0.5, 1.0]}),
        (
            "lwpr",
            {"n_epochs": 2, "w_gen": 0.2, "norm_in": "auto", "norm_out": "auto", "seed": 0},
            {"init_D": [5.0, 25.0]},
        ),
        ("gwdl", {"order": 2}, {"diff_intercept": [True, False], "ridge": [0.0, 1e-6]}),
    ],
)
def test_lodo_select_gives_the_numbers_of_the_hand_written_loop(method, params, grid):
    channels = _channels()
    for direction in ("normal", "parallel"):
        best, table = lodo_select(method, params, grid, channels, direction)
        ref = _lodo_by_hand(method, params, grid, channels, direction)
        keys = sorted(grid)
        assert list(table.columns) == [*keys, "cv_mse_N2"]
        got = [tuple(r) for r in table.itertuples(index=False)]
        assert got == ref  # bit for bit, in ParameterGrid (= sorted keys, product) order
        i = int(np.argmin([r[-1] for r in ref]))
        assert best == {**params, **dict(zip(keys, ref[i][:-1]))}
        assert best.get("seed", 0) == params.get("seed", 0)  # config keys pass through


@pytest.mark.filterwarnings("ignore:One or more of the test scores are non-finite", "ignore:invalid value encountered")
def test_lodo_select_failing_candidates_score_inf():
    channels = _channels(K=3)
    # bandwidth as a vector of the wrong length fails in every fold: inf, the other wins
    with pytest.warns(FitFailedWarning, match="3 fits failed"):
        best, table = lodo_select("lwr", {}, {"bandwidth": [[1.0, 2.0], 0.5]}, channels, "normal")
    assert np.isinf(table.cv_mse_N2[0]) and np.isfinite(table.cv_mse_N2[1]) and best["bandwidth"] == 0.5
    with pytest.raises(FloatingPointError, match="every CV candidate"):
        lodo_select("lwr", {}, {"bandwidth": [[1.0, 2.0]]}, channels, "normal")
