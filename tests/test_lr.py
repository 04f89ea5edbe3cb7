"""LR policy (paper 000, eqs. 4-7) against known linear laws."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lfd.policies import LR


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 6), st.integers(0, 10_000))
def test_lr_recovers_exact_linear_law(d, seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(40, d))
    w = rng.normal(size=d)
    b = rng.normal()
    m = LR().fit(X, X @ w + b)
    np.testing.assert_allclose(m.coef_, w, atol=1e-8)
    assert m.intercept_ == pytest.approx(b, abs=1e-8)
    np.testing.assert_allclose(m.w_, np.r_[w, b], atol=1e-8)  # phi = [s 1]


def test_lr_normal_equations_eq7():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(200, 3))
    y = X @ [0.5, -2.0, 3.0] + 1.0 + 0.1 * rng.normal(size=200)
    Phi = np.c_[X, np.ones(200)]
    H = Phi.T @ Phi
    w1 = Phi.T @ y
    w_eq7 = np.linalg.solve(H, w1)  # eq. (7): w = H^-1 w_1
    np.testing.assert_allclose(LR().fit(X, y).w_, w_eq7, rtol=1e-10)


def test_lr_rejects_bad_input():
    m = LR().fit(np.ones((5, 2)) * np.arange(5)[:, None], np.arange(5.0))
    with pytest.raises(ValueError, match="features"):
        m.predict(np.ones((3, 3)))
    with pytest.raises(ValueError, match="NaN|infinity"):
        LR().fit(np.array([[np.nan], [1.0]]), np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="ridge"):
        LR(ridge=-1).fit(np.ones((3, 1)), np.ones(3))
