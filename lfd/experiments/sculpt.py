"""Sculpting studies of paper 000: which data, which methods, which metrics.

Policy inputs (paper 000, Sec. IV-B)::

    s_n = [x_n, xd_n, xdd_n]                 (c_n = 0)
    s_p = [x_p, xd_p, xdd_p, x_n, xd_n]      (c_p = [x_n, xd_n])

Forces are the force-sensor readings ``f_N``; all channels come from the
time-aligned demonstrations (DTW to the reference demo, Sec. IV-C).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import pandas as pd

__all__ = [
    "DIRECTIONS",
    "policy_inputs",
    "stack_training_data",
    "table1",
    "make_policy",
    "fit_kwargs",
    "Table1Result",
]

DIRECTIONS = ("normal", "parallel")


def policy_inputs(x: np.ndarray, xd: np.ndarray, xdd: np.ndarray, direction: str) -> np.ndarray:
    """Policy input matrix of one direction.

    Parameters
    ----------
    x, xd, xdd : ndarray, shape (N, 2)
        Position (m), velocity (m/s), acceleration (m/s^2), ``[normal, parallel]``.
    direction : {"normal", "parallel"}

    Returns
    -------
    ndarray, shape (N, 3) for normal, (N, 5) for parallel
    """
    if direction == "normal":
        return np.column_stack([x[:, 0], xd[:, 0], xdd[:, 0]])
    if direction == "parallel":
        return np.column_stack([x[:, 1], xd[:, 1], xdd[:, 1], x[:, 0], xd[:, 0]])
    raise ValueError(f"direction must be one of {DIRECTIONS}, got {direction!r}")


def stack_training_data(channels: dict[str, np.ndarray], direction: str):
    """Concatenate aligned demos into ``(X, y, groups)`` for one direction.

    Parameters
    ----------
    channels : dict
        Aligned channels ``x_m``, ``xd_m_s``, ``xdd_m_s2``, ``f_N``, each of
        shape (K, T, 2).
    direction : {"normal", "parallel"}

    Returns
    -------
    X : ndarray, shape (K*T, n_features)
    y : ndarray, shape (K*T,)
        Force in N.
    groups : ndarray of int, shape (K*T,)
        Demo index of each row (demo k occupies rows k*T .. (k+1)*T-1, as the
        paper's ``s_i^(k) = s_{i+N(k-1)}``).
    """
    d = DIRECTIONS.index(direction) if direction in DIRECTIONS else None
    if d is None:
        raise ValueError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
    x, xd, xdd, f = (np.asarray(channels[k]) for k in ("x_m", "xd_m_s", "xdd_m_s2", "f_N"))
    K, T = x.shape[:2]
    X = np.concatenate([policy_inputs(x[k], xd[k], xdd[k], direction) for k in range(K)])
    y = f[:, :, d].reshape(-1)
    groups = np.repeat(np.arange(K), T)
    return X, y, groups


def make_policy(name: str, params: dict[str, Any] | None = None):
    """Instantiate a force policy by method name (``lr``, ``lwr``, ``lwpr``, ``gwdl``): the estimator
    class of :mod:`lfd.policies` (its ``__all__``) whose lower-cased name is ``name``.

    ``params`` are the config's ``method.params``: the estimator's parameters, except that
    the config's ``seed`` (the project's one name for randomness) is scikit-learn's
    ``random_state``. This is the one place that builds an estimator from a config.
    """
    from .. import policies

    registry = {cls_name.lower(): getattr(policies, cls_name) for cls_name in policies.__all__}
    if name not in registry:
        raise ValueError(f"unknown method {name!r}; choose one of {sorted(registry)} (config group method/)")
    cls = registry[name]
    kw = dict(params or {})
    if "seed" in kw:
        if "random_state" in kw:
            raise ValueError(f"method.params of {name} sets both seed and random_state; keep seed")
        kw["random_state"] = kw.pop("seed")
    return cls(**kw)


def fit_kwargs(est, groups) -> dict[str, Any]:
    """``{"groups": groups}`` for a policy whose ``fit`` takes the demo index (GWDL), else ``{}``."""
    from sklearn.utils.validation import has_fit_parameter

    return {"groups": groups} if has_fit_parameter(est, "groups") else {}


@dataclass
class Table1Result:
    """Mean square force estimation error per demo and direction (Table I).

    Attributes
    ----------
    mse : pandas.DataFrame
        Index ``direction``, columns ``Demo1..DemoK``, values in N^2.
    predictions : dict
        direction -> ndarray (K, T) of estimated forces (N).
    targets : dict
        direction -> ndarray (K, T) of demonstrated forces (N).
    """

    mse: pd.DataFrame
    predictions: dict[str, np.ndarray]
    targets: dict[str, np.ndarray]


def table1(channels: dict[str, np.ndarray], policy_factory: Callable[[], Any]) -> Table1Result:
    """Fit one policy per direction on all aligned demos; MSE per demo (Table I).

    Parameters
    ----------
    channels : dict
        Aligned channels (K, T, 2) (see :func:`stack_training_data`).
    policy_factory : callable
        Returns a fresh, unfitted estimator.
    """
    K, T = np.asarray(channels["x_m"]).shape[:2]
    rows, preds, targets = {}, {}, {}
    for direction in DIRECTIONS:
        X, y, groups = stack_training_data(channels, direction)
        est = policy_factory()
        est.fit(X, y, **fit_kwargs(est, groups))
        yhat = np.asarray(est.predict(X)).reshape(K, T)
        yk = y.reshape(K, T)
        rows[direction] = [float(np.mean((yk[k] - yhat[k]) ** 2)) for k in range(K)]
        preds[direction], targets[direction] = yhat, yk
    mse = pd.DataFrame.from_dict(rows, orient="index", columns=[f"Demo{k + 1}" for k in range(K)])
    mse.index.name = "direction"
    if not np.all(np.isfinite(mse.to_numpy())):
        raise FloatingPointError("Table I contains non-finite errors; check the aligned demonstrations")
    return Table1Result(mse=mse, predictions=preds, targets=targets)
