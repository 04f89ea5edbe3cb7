"""Generalisation of force policies to new motion plans (paper 000, Sec. IV-D).

For a new desired plan ``s'`` each policy predicts the force profile
``f' = pi'(s')``; the device runs that profile open loop, in the same world and
under the same admittance dynamics, and the realised positions ``x_hat`` are
compared with the plan::

    E_n = sum_i (x'_n,i - x_hat_n,i)^2,   E_p = sum_i (x'_p,i - x_hat_p,i)^2     [m^2]

over the plan's samples at the device rate (1 kHz).

Plans (Sec. IV-D): ``x'_n = scale_n * x_n^(3)`` and ``x'_p = scale_p * x_p^(3)``
where ``x^(3)`` is the recorded (encoder) trajectory of the reference demo
(demo 3); ``xd'`` and ``xdd'`` are computed from ``x'`` with the same
estimator the device uses for recorded data. Table II: ``scale_n = 0.8``
(interpolation); Table III: ``scale_n = 1.2`` (extrapolation); Fig. 6:
``scale_n = 0.8, scale_p = 1.1``.

Hyper-parameters (LWR bandwidth, LWPR ``init_D``, ...) are chosen per
direction by leave-one-demonstration-out cross-validation of the force
prediction error on the *training* demonstrations only: the test plans are
never seen when choosing them.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from .sculpt import DIRECTIONS, fit_kwargs, make_policy, policy_inputs, stack_training_data

log = logging.getLogger(__name__)

__all__ = [
    "Plan",
    "make_plan",
    "fit_direction",
    "lodo_select",
    "FittedPolicy",
    "fit_policy",
    "Execution",
    "execute_plan",
    "plan_deviation",
    "train_mse",
    "gwdl_range",
    "variant_name",
]


def variant_name(method: str, params: dict | None = None) -> str:
    """Readable cell-name part of a method variant: ``method=gwdl,order=3``."""
    if method == "gwdl":
        return f"method=gwdl,order={int((params or {}).get('order', 1))}"
    return f"method={method}"


@dataclass
class Plan:
    """A desired motion plan ``s'`` at the device rate.

    Attributes
    ----------
    t : ndarray, shape (N,)
    x, xd, xdd : ndarray, shape (N, 2)
        Desired position (m), velocity, acceleration, ``[normal, parallel]``.
    scale_n, scale_p : float
    """

    t: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    scale_n: float
    scale_p: float

    def inputs(self, direction: str) -> np.ndarray:
        return policy_inputs(self.x, self.xd, self.xdd, direction)


def make_plan(t: np.ndarray, x_ref: np.ndarray, scale_n: float, scale_p: float, dt: float, cutoff_Hz: float) -> Plan:
    """Scale the reference demo's recorded trajectory into a new plan.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Times of the reference demo (s).
    x_ref : ndarray, shape (N, 2)
        Its recorded positions (m).
    scale_n, scale_p : float
        Scale factors (> 0) of the normal and parallel positions.
    """
    from ..align.derivatives import estimate_derivatives

    for name, v in (("scale_n", scale_n), ("scale_p", scale_p)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    x = np.asarray(x_ref, float) * np.array([scale_n, scale_p])
    xd, xdd = estimate_derivatives(x, dt, cutoff_Hz)
    return Plan(t=np.asarray(t, float), x=x, xd=xd, xdd=xdd, scale_n=float(scale_n), scale_p=float(scale_p))


def fit_direction(method: str, params: dict, X: np.ndarray, y: np.ndarray, groups: np.ndarray):
    """Fit one direction's policy on ``(X, y)``; a policy whose ``fit`` takes ``groups``
    (GWDL) gets the demo index. LWPR's ``norm_in/norm_out="auto"`` are resolved by its
    ``fit`` from these training rows."""
    est = make_policy(method, params)
    return est.fit(X, y, **fit_kwargs(est, groups))


def _neg_mse(y_true, y_pred) -> float:
    # the held-out force MSE in N^2, computed as before the move to GridSearchCV (same bits)
    return float(np.mean((np.asarray(y_pred) - y_true) ** 2))


def lodo_select(method: str, params: dict, grid: dict[str, list], channels: dict[str, np.ndarray], direction: str):
    """Leave-one-demonstration-out choice of hyper-parameters for one direction.

    ``GridSearchCV(cv=LeaveOneGroupOut())`` over ``grid`` (groups = demo index); a policy
    whose ``fit`` takes ``groups`` (GWDL) gets the training demos' indices through
    scikit-learn's metadata routing. A candidate that fails on a fold (e.g. a singular
    system) scores ``inf`` there, with a warning. Ties go to the first candidate in
    ``ParameterGrid`` order (keys sorted).

    Returns
    -------
    best : dict
        ``params`` updated with the chosen grid values.
    table : pandas.DataFrame
        One row per candidate: its values and the mean held-out force MSE (N^2).
    """
    import sklearn
    from sklearn.metrics import make_scorer
    from sklearn.model_selection import GridSearchCV, LeaveOneGroupOut

    X, y, groups = stack_training_data(channels, direction)
    K = int(groups.max()) + 1
    if not grid:
        return dict(params), pd.DataFrame()
    if K < 2 or (method == "gwdl" and K < 3):
        raise ValueError(f"leave-one-demo-out CV for {method} needs more demonstrations (have {K})")
    keys = sorted(grid)
    est = make_policy(method, params)
    search = GridSearchCV(
        est,
        {k: list(grid[k]) for k in keys},
        scoring=make_scorer(_neg_mse, greater_is_better=False),
        cv=LeaveOneGroupOut(),
        refit=False,
        error_score=-np.inf,
    )
    log.info(
        "LODO CV %s %s: %d candidates x %d demos", method, direction, int(np.prod([len(grid[k]) for k in keys])), K
    )
    with sklearn.config_context(enable_metadata_routing=True):
        if fit_kwargs(est, groups):
            est.set_fit_request(groups=True)
        try:
            search.fit(X, y, groups=groups)
        except ValueError as exc:
            if "fits failed" not in str(exc):
                raise
            raise FloatingPointError(f"every CV candidate of {method} failed for the {direction} direction") from exc
    res = search.cv_results_
    table = pd.DataFrame(
        [{**cand, "cv_mse_N2": -float(score)} for cand, score in zip(res["params"], res["mean_test_score"])]
    )
    best_row = table.iloc[int(np.argmin(table["cv_mse_N2"].to_numpy()))]
    if not np.isfinite(best_row["cv_mse_N2"]):
        raise FloatingPointError(f"every CV candidate of {method} failed for the {direction} direction")
    best = {**params, **{k: _py(best_row[k]) for k in keys}}
    return best, table


def _py(v):
    return v.item() if isinstance(v, np.generic) else v


@dataclass
class FittedPolicy:
    """One policy per direction, with the hyper-parameters chosen by CV."""

    method: str
    estimators: dict[str, Any]
    params: dict[str, dict]
    cv_tables: dict[str, pd.DataFrame] = field(default_factory=dict)

    def predict(self, plan: Plan) -> np.ndarray:
        """Forces ``f' = pi'(s')`` of shape (N, 2) in N."""
        f = np.column_stack([np.asarray(self.estimators[d].predict(plan.inputs(d))).reshape(-1) for d in DIRECTIONS])
        if not np.all(np.isfinite(f)):
            raise FloatingPointError(f"{self.method} predicted non-finite forces for the plan")
        return f


def fit_policy(method: str, params: dict, grid: dict[str, list], channels: dict[str, np.ndarray]) -> FittedPolicy:
    """CV-select hyper-parameters and fit both directions on all training demos."""
    ests, chosen, tables = {}, {}, {}
    for d in DIRECTIONS:
        best, table = lodo_select(method, params, grid, channels, d)
        X, y, groups = stack_training_data(channels, d)
        ests[d] = fit_direction(method, best, X, y, groups)
        chosen[d], tables[d] = best, table
        log.info("%s %s: chosen %s", method, d, {k: best[k] for k in grid} if grid else "(no CV grid)")
    return FittedPolicy(method=method, estimators=ests, params=chosen, cv_tables=tables)


@dataclass
class Execution:
    """The result of running a policy's force profile on the device.

    ``dev_n``, ``dev_p``: largest deviation from the plan as a fraction of the plan's range
    (:func:`plan_deviation`), the basis of the task outcome.
    """

    plan: Plan
    f_pred: np.ndarray
    x_hat: np.ndarray
    E_n: float
    E_p: float
    dev_n: float = np.nan
    dev_p: float = np.nan


def plan_deviation(x_plan: np.ndarray, x_hat: np.ndarray) -> tuple[float, float]:
    """Largest deviation of the realised positions from the plan, per direction, as a
    fraction of the plan's range there: ``max_i |x_hat_i - x'_i| / max_i |x'_i|``.

    Parameters
    ----------
    x_plan, x_hat : ndarray, shape (N, 2)
        Planned and realised positions ``[normal, parallel]`` (m).

    Returns
    -------
    dev_n, dev_p : float
    """
    x_plan, x_hat = np.asarray(x_plan, float), np.asarray(x_hat, float)
    err = np.max(np.abs(x_hat - x_plan), axis=0)
    rng = np.max(np.abs(x_plan), axis=0)
    rng = np.where(rng > 0, rng, np.nan)
    return float(err[0] / rng[0]), float(err[1] / rng[1])


def execute_plan(world, policy: FittedPolicy, plan: Plan, label: str = "execution") -> Execution:
    """Predict the forces of ``plan``, run them open loop, score the tracking."""
    f = policy.predict(plan)
    traj = world.execute(plan.t, f, label=label)
    x_hat = np.column_stack([np.interp(plan.t, traj.t, traj.x[:, i]) for i in range(2)])
    err = plan.x - x_hat
    dev_n, dev_p = plan_deviation(plan.x, x_hat)
    return Execution(
        plan=plan,
        f_pred=f,
        x_hat=x_hat,
        E_n=float(np.sum(err[:, 0] ** 2)),
        E_p=float(np.sum(err[:, 1] ** 2)),
        dev_n=dev_n,
        dev_p=dev_p,
    )


def train_mse(policy: FittedPolicy, channels: dict[str, np.ndarray]) -> pd.DataFrame:
    """Mean square force error of a fitted policy on its aligned training demos (Table I).

    Returns
    -------
    pandas.DataFrame
        Index ``direction``, columns ``Demo1..DemoK``, N^2.
    """
    rows = {}
    K, T = np.asarray(channels["x_m"]).shape[:2]
    for d in DIRECTIONS:
        X, y, _ = stack_training_data(channels, d)
        yhat = np.asarray(policy.estimators[d].predict(X)).reshape(K, T)
        rows[d] = [float(np.mean((y.reshape(K, T)[k] - yhat[k]) ** 2)) for k in range(K)]
    df = pd.DataFrame.from_dict(rows, orient="index", columns=[f"Demo{k + 1}" for k in range(K)])
    df.index.name = "direction"
    return df


def gwdl_range(policy: FittedPolicy, plan: Plan) -> dict[str, float]:
    """How far a plan leaves GWDL's average plan ``s_av`` (eq. 10), printed by the aggregate.

    Returns, in mm for positions: the plan's and s_av's largest depth ``x_n`` and parallel
    position ``x_p``; ``beyond_n`` the fraction of the plan's samples deeper than s_av ever
    goes; ``gap_n_mm`` the largest depth gap between a plan sample and its eq. (12) nearest
    s_av point (normal policy); ``dw1_over_w_xn`` the ratio of the x_n slope of Delta w_1
    (eq. 14) to that of w (eq. 7) in the normal policy. Empty for methods other than GWDL.
    """
    if policy.method != "gwdl":
        return {}
    est_n, est_p = policy.estimators["normal"], policy.estimators["parallel"]
    s_n, s_p = plan.inputs("normal"), plan.inputs("parallel")
    idx = est_n.nearest_average_point(s_n)
    sav_n = est_n.s_av_[:, 0]
    return {
        "plan_n_max_mm": 1e3 * float(np.max(plan.x[:, 0])),
        "sav_n_max_mm": 1e3 * float(np.max(sav_n)),
        "plan_p_max_mm": 1e3 * float(np.max(plan.x[:, 1])),
        "sav_p_max_mm": 1e3 * float(np.max(est_p.s_av_[:, 0])),
        "beyond_n": float(np.mean(s_n[:, 0] > np.max(sav_n))),
        "beyond_p": float(np.mean(s_p[:, 0] > np.max(est_p.s_av_[:, 0]))),
        "gap_n_mm": 1e3 * float(np.max(np.abs(s_n[:, 0] - sav_n[idx]))),
        "dw1_over_w_xn": float(np.ravel(est_n.dw_[0])[0] / np.ravel(est_n.w_)[0])
        if np.ravel(est_n.w_)[0] != 0
        else np.nan,
    }
