"""Stages of the generalisation studies (paper 000, Tables II-III, Figs. 4-6).

``fit-policy``  (method variant x seed): CV-select hyper-parameters on the
                training demos, fit both directions, pickle the policy.
``generalize``  (study x variant x seed): execute the policy's forces for every
                plan of the study's scale grid; errors E_n, E_p per plan.
``aggregate``   (study): in :mod:`lfd.stages.sculpt_aggregate`.
"""

from __future__ import annotations

import itertools
import json
import logging
import pickle
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf
from tqdm.auto import tqdm

from .. import tracking
from ..claims import evaluate_claim
from ..config import LfdConfig, config_hash, flatten
from ..data import atomic_path, atomic_write_text, load_arrays, load_demo, save_arrays
from ..sim.errors import SimulationDiverged
from .sculpt import check_aligned

log = logging.getLogger(__name__)

__all__ = ["fit_policy_stage", "generalize", "variant_label", "variant_token", "evaluate_claim"]

CHANNELS = ("x_m", "xd_m_s", "xdd_m_s2", "f_N")


def variant_label(variant: str) -> str:
    """``method=gwdl,order=3`` -> ``GWDL-3``; ``method=lr`` -> ``LR``."""
    kv = dict(p.split("=", 1) for p in variant.split(","))
    name = kv.pop("method").upper()
    return name + ("-" + "-".join(kv.values()) if kv else "")


def variant_token(variant: str) -> str:
    """``method=gwdl,order=3`` -> ``gwdl3`` (the token claims use)."""
    return variant_label(variant).replace("-", "").lower()


def _world(c: LfdConfig):
    from .sculpt import sculpt_world

    return sculpt_world(c)


# ------------------------------------------------------------------ fit-policy
def fit_policy_stage(cfg: DictConfig, c: LfdConfig) -> Path:
    """Fit one method variant on the aligned demos of one seed (CV on training demos only)."""
    from ..experiments.sculpt_generalize import fit_policy

    arrays, meta = load_arrays(cfg.paths.aligned, required=("t_s", *CHANNELS))
    check_aligned(cfg, c, meta)
    channels = {k: arrays[k] for k in CHANNELS}
    params = OmegaConf.to_container(cfg.method.params, resolve=True)
    grid = OmegaConf.to_container(cfg.method.cv_grid, resolve=True)
    log.info(
        "fitting %s on %d aligned demos (seed %d), CV grid %s",
        c.method.variant,
        channels["x_m"].shape[0],
        c.seed,
        grid or "none",
    )
    pol = fit_policy(c.method.name, params, grid, channels)
    out_dir = Path(cfg.paths.policy_dir)
    cv = (
        pd.concat([t.assign(direction=d) for d, t in pol.cv_tables.items() if len(t)], ignore_index=True)
        if any(len(t) for t in pol.cv_tables.values())
        else pd.DataFrame()
    )
    atomic_write_text(out_dir / "cv.csv", cv.to_csv(index=False))
    chosen = {d: {k: _jsonable(v) for k, v in p.items()} for d, p in pol.params.items()}
    atomic_write_text(
        out_dir / "chosen.json",
        json.dumps(
            {"variant": c.method.variant, "seed": c.seed, "chosen": chosen, "reference": meta.get("reference")},
            indent=2,
            sort_keys=True,
        ),
    )
    with atomic_path(out_dir / "policy.pkl") as tmp:
        with open(tmp, "wb") as fh:
            pickle.dump(pol, fh, protocol=pickle.HIGHEST_PROTOCOL)
    log.info("wrote %s", out_dir / "policy.pkl")
    return out_dir / "policy.pkl"


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _load_policy(path: Path):
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: run `python -m lfd fit-policy` for this method and seed first")
    try:
        with open(path, "rb") as fh:
            return pickle.load(fh)
    except (pickle.UnpicklingError, EOFError, AttributeError) as exc:
        raise FileNotFoundError(f"{path} is corrupted ({exc}); delete it and re-run fit-policy") from exc


# ------------------------------------------------------------------ generalize
def generalize(cfg: DictConfig, c: LfdConfig) -> Path:
    """Execute one fitted policy on every plan of the study's scale grid."""
    from ..experiments.sculpt_generalize import train_mse
    from ..stages.sculpt import demo_paths

    pol = _load_policy(Path(cfg.paths.policy_dir) / "policy.pkl")
    aligned, ameta = load_arrays(cfg.paths.aligned, required=("t_s", *CHANNELS))
    check_aligned(cfg, c, ameta)
    mse = train_mse(pol, {k: aligned[k] for k in CHANNELS})  # Table I of this method
    chosen = json.loads((Path(cfg.paths.policy_dir) / "chosen.json").read_text())
    ref = int(chosen.get("reference") if chosen.get("reference") is not None else c.task.n_demos - 1)
    ref_demo = load_demo(demo_paths(cfg.paths.demos_dir, c.task.n_demos)[ref], kind="sculpt")
    world = _world(c)
    grid = list(itertools.product(c.study.scales_n, c.study.scales_p))
    h = config_hash(cfg)
    cell = Path(cfg.paths.cell_dir)
    info = tracking.read_init(cfg.paths.tracking_init, c.study.name) if c.tracking.enabled else {}
    params = _cell_params(cfg, chosen)
    # the cell's name is its directory's (medium=<name>,method=...,seed=<n> in a study over media)
    with tracking.cell_run(
        c.tracking, c.study.experiment, c.study.name, cell.name, params, h, parent_run_id=info.get("parent_run_id")
    ) as ml:
        df, xs, fs = _execute_grid(world, pol, c, ref_demo, grid, cell.name, ml)
        _write_cell(cell, c, df, mse, ref_demo, grid, xs, fs)
        metrics = _cell_metrics(df, mse, len(grid))
        if ml is not None:
            ml.log_metrics(metrics)
            ml.log_table(df, artifact_file="tables/errors.json")
            ml.log_table(mse.reset_index(), artifact_file="tables/train_mse.json")
            ml.log_artifact(str(cell / "errors.csv"), artifact_path="files")
            ml.log_artifact(str(cell / "train_mse.csv"), artifact_path="files")
            ml.log_artifact(str(Path(cfg.paths.policy_dir) / "chosen.json"), artifact_path="files")
            _log_execution_figure(ml, c, cell.name, grid, df, xs, fs, ref_demo, c.sim.device.dt_s)
        # written last: its presence marks the cell as finished
        atomic_write_text(
            cell / "metrics.json", json.dumps({"metrics": metrics, "config_hash": h}, indent=2, sort_keys=True)
        )
    log.info("errors of %s seed %d:\n%s", c.method.variant, c.seed, df.to_string())
    return cell / "errors.csv"


def _cell_params(cfg: DictConfig, chosen: dict) -> dict:
    """The cell run's params: the flattened config and the hyper-parameters CV chose (``chosen.<direction>.<key>``)."""
    params = flatten(cfg)
    params.update(
        {
            f"chosen.{d}.{k}": v
            for d, p in chosen["chosen"].items()
            for k, v in p.items()
            if k in (cfg.method.cv_grid or {})
        }
    )
    return params


def _execute_grid(world, pol, c: LfdConfig, ref_demo, grid, name: str, ml):
    """Execute the policy on the plan of each grid point: the rows of ``errors.csv`` (a diverged
    execution is a row with status ``diverged``, its positions and forces zeros) and each
    execution's realised positions and forces."""
    from ..experiments.sculpt_generalize import gwdl_range, make_plan

    rows, xs, fs = [], [], []
    for i, (sn, sp) in enumerate(tqdm(grid, desc=f"{c.study.name} {name}", disable=None, unit="plan")):
        plan = make_plan(ref_demo["t_s"], ref_demo["x_m"], sn, sp, c.sim.device.dt_s, c.task.sensors.filter_cutoff_Hz)
        diag = gwdl_range(pol, plan)  # how far the plan leaves GWDL's s_av (GWDL only)
        row, x_hat, f_pred = _execute_one(
            world, pol, plan, f"{c.method.variant} on plan scale_n={sn:g}, scale_p={sp:g}"
        )
        rows.append({"scale_n": sn, "scale_p": sp, **row, **diag})
        xs.append(x_hat)
        fs.append(f_pred)
        if ml is not None and len(grid) > 1:
            ml.log_metric("plans_done", i + 1, step=i + 1)  # live progress in the UI
        if (i + 1) % 6 == 0 or i + 1 == len(grid):
            log.info("executed %d/%d plans", i + 1, len(grid))
    return pd.DataFrame(rows), xs, fs


def _execute_one(world, pol, plan, label: str):
    """One execution's errors and outcome (the columns of ``errors.csv`` after the plan's scales),
    realised positions and predicted forces."""
    from ..experiments.sculpt_generalize import execute_plan

    try:
        ex = execute_plan(world, pol, plan, label=label)
        row = {"E_n": ex.E_n, "E_p": ex.E_p, "status": "ok", "dev_n": ex.dev_n, "dev_p": ex.dev_p}
        row.update({"x_hat_n_end_mm": 1e3 * ex.x_hat[-1, 0], "x_hat_p_end_mm": 1e3 * ex.x_hat[-1, 1]})
        return row, ex.x_hat, ex.f_pred
    except (SimulationDiverged, FloatingPointError) as exc:
        # a policy whose forces blow up the device failed the task: that is a
        # result, recorded as such (never as a number)
        log.warning("%s", exc)
        row = {"E_n": np.nan, "E_p": np.nan, "status": "diverged", "dev_n": np.nan, "dev_p": np.nan}
        row.update({"x_hat_n_end_mm": np.nan, "x_hat_p_end_mm": np.nan})
        return row, np.zeros_like(plan.x), np.zeros_like(plan.x)


def _write_cell(cell: Path, c: LfdConfig, df: pd.DataFrame, mse: pd.DataFrame, ref_demo, grid, xs, fs) -> None:
    """The cell's ``train_mse.csv``, ``errors.csv`` and ``executions.npz`` (the plans' executions)."""
    atomic_write_text(cell / "train_mse.csv", mse.to_csv(float_format="%.6g"))
    atomic_write_text(cell / "errors.csv", df.to_csv(index=False, float_format="%.8g"))
    save_arrays(
        cell / "executions.npz",
        {
            "t_s": ref_demo["t_s"],
            "x_ref_m": ref_demo["x_m"],
            "x_hat_m": np.stack(xs),
            "f_pred_N": np.stack(fs),
            "scales": np.array(grid, float),
        },
        {"variant": c.method.variant, "seed": c.seed, "status": list(df.status)},
    )


def _cell_metrics(df: pd.DataFrame, mse: pd.DataFrame, n_plans: int) -> dict[str, float]:
    """The cell run's metrics: errors and deviations of each executed plan (suffixed ``_sn<..>_sp<..>``
    in a sweep), the number diverged, and Table I's errors on the training demos."""
    metrics = {}
    for r in df[df.status == "ok"].itertuples():
        tag = "" if n_plans == 1 else f"_sn{r.scale_n:g}_sp{r.scale_p:g}"
        metrics[f"E_n{tag}"] = r.E_n
        metrics[f"E_p{tag}"] = r.E_p
        metrics[f"dev_n{tag}"] = r.dev_n
        metrics[f"dev_p{tag}"] = r.dev_p
    metrics["n_diverged"] = float((df.status != "ok").sum())
    metrics.update({f"train_mse_{d}_{col}": float(mse.loc[d, col]) for d in mse.index for col in mse.columns})
    return metrics


def _log_execution_figure(ml, c, name, grid, df, xs, fs, ref_demo, dt) -> None:
    """The cell run's figure (MLflow only, no file): forces and realised positions on its first executed plan."""
    from types import SimpleNamespace

    from ..experiments.sculpt_generalize import make_plan
    from ..plots.sculpt import plot_generalization, plt

    k = next((i for i, st in enumerate(df.status) if st == "ok"), None)
    if k is None:  # every plan diverged: the run says so in its metrics (n_diverged), there is no execution to draw
        return
    sn, sp = grid[k]
    plan = make_plan(ref_demo["t_s"], ref_demo["x_m"], sn, sp, dt, c.task.sensors.filter_cutoff_Hz)
    fig = plot_generalization(
        plan,
        {variant_label(c.method.variant): SimpleNamespace(f_pred=fs[k], x_hat=xs[k])},
        title=f"{c.study.name} {name}: plan scale_n={sn:g}, scale_p={sp:g}",
    )
    ml.log_figure(fig, "figures/execution.png")
    plt.close(fig)
