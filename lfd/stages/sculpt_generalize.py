"""Stages of the generalisation studies (paper 000, Tables II-III, Figs. 4-6).

``fit-policy``  (method variant x seed): CV-select hyper-parameters on the
                training demos, fit both directions, pickle the policy.
``generalize``  (study x variant x seed): execute the policy's forces for every
                plan of the study's scale grid; errors E_n, E_p per plan.
``aggregate``   (study): mean +- sd over seeds, paper's numbers beside ours,
                Fig. 4-6 look-alikes, sweep heat maps, the claims table.
"""

from __future__ import annotations

import itertools
import json
import logging
import pickle
import re
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf
from tqdm.auto import tqdm

from .. import tracking
from ..config import LfdConfig, config_hash, flatten, parse_variant
from ..data import atomic_path, atomic_write_text, load_arrays, load_demo, save_arrays
from ..sim.errors import SimulationDiverged

log = logging.getLogger(__name__)

__all__ = ["fit_policy_stage", "generalize", "aggregate_generalize", "variant_label", "evaluate_claim"]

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
    channels = {k: arrays[k] for k in CHANNELS}
    params = OmegaConf.to_container(cfg.method.params, resolve=True)
    grid = OmegaConf.to_container(cfg.method.cv_grid, resolve=True)
    log.info("fitting %s on %d aligned demos (seed %d), CV grid %s", c.method.variant, channels["x_m"].shape[0], c.seed, grid or "none")
    pol = fit_policy(c.method.name, params, grid, channels)
    out_dir = Path(cfg.paths.policy_dir)
    cv = pd.concat([t.assign(direction=d) for d, t in pol.cv_tables.items() if len(t)], ignore_index=True) if any(len(t) for t in pol.cv_tables.values()) else pd.DataFrame()
    atomic_write_text(out_dir / "cv.csv", cv.to_csv(index=False))
    chosen = {d: {k: _jsonable(v) for k, v in p.items()} for d, p in pol.params.items()}
    atomic_write_text(out_dir / "chosen.json", json.dumps({"variant": c.method.variant, "seed": c.seed, "chosen": chosen, "reference": meta.get("reference")}, indent=2, sort_keys=True))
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
    from ..experiments.sculpt_generalize import execute_plan, make_plan
    from ..stages.sculpt import demo_paths

    pol = _load_policy(Path(cfg.paths.policy_dir) / "policy.pkl")
    chosen = json.loads((Path(cfg.paths.policy_dir) / "chosen.json").read_text())
    ref = int(chosen.get("reference") if chosen.get("reference") is not None else c.task.n_demos - 1)
    ref_demo = load_demo(demo_paths(cfg.paths.demos_dir, c.task.n_demos)[ref], kind="sculpt")
    world = _world(c)
    dt = c.sim.device.dt_s
    grid = list(itertools.product(c.study.scales_n, c.study.scales_p))
    h = config_hash(cfg)
    cell = Path(cfg.paths.cell_dir)
    info = tracking.read_init(cfg.paths.tracking_init, c.study.name) if c.tracking.enabled else {}
    params = flatten(cfg)
    params.update({f"chosen.{d}.{k}": v for d, p in chosen["chosen"].items() for k, v in p.items() if k in (cfg.method.cv_grid or {})})
    with tracking.cell_run(c.tracking, c.study.experiment, c.study.name, f"{c.method.variant},seed={c.seed}", params, h, parent_run_id=info.get("parent_run_id")) as ml:
        rows, xs, fs = [], [], []
        for i, (sn, sp) in enumerate(tqdm(grid, desc=f"{c.study.name} {c.method.variant} seed {c.seed}", disable=None, unit="plan")):
            plan = make_plan(ref_demo["t_s"], ref_demo["x_m"], sn, sp, dt, c.task.sensors.filter_cutoff_Hz)
            try:
                ex = execute_plan(world, pol, plan, label=f"{c.method.variant} on plan scale_n={sn:g}, scale_p={sp:g}")
                rows.append({"scale_n": sn, "scale_p": sp, "E_n": ex.E_n, "E_p": ex.E_p, "status": "ok"})
                xs.append(ex.x_hat)
                fs.append(ex.f_pred)
            except (SimulationDiverged, FloatingPointError) as exc:
                # a policy whose forces blow up the device failed the task: that is a
                # result, recorded as such (never as a number)
                log.warning("%s", exc)
                rows.append({"scale_n": sn, "scale_p": sp, "E_n": np.nan, "E_p": np.nan, "status": "diverged"})
                xs.append(np.zeros_like(plan.x))
                fs.append(np.zeros_like(plan.x))
            if ml is not None and len(grid) > 1:
                ml.log_metric("plans_done", i + 1, step=i + 1)  # live progress in the UI
            if (i + 1) % 6 == 0 or i + 1 == len(grid):
                log.info("executed %d/%d plans", i + 1, len(grid))
        df = pd.DataFrame(rows)
        atomic_write_text(cell / "errors.csv", df.to_csv(index=False, float_format="%.8g"))
        save_arrays(
            cell / "executions.npz",
            {"t_s": ref_demo["t_s"], "x_ref_m": ref_demo["x_m"], "x_hat_m": np.stack(xs), "f_pred_N": np.stack(fs), "scales": np.array(grid, float)},
            {"variant": c.method.variant, "seed": c.seed, "status": list(df.status)},
        )
        ok = df[df.status == "ok"]
        metrics = {}
        for r in ok.itertuples():
            tag = "" if len(grid) == 1 else f"_sn{r.scale_n:g}_sp{r.scale_p:g}"
            metrics[f"E_n{tag}"] = r.E_n
            metrics[f"E_p{tag}"] = r.E_p
        metrics["n_diverged"] = float((df.status != "ok").sum())
        if ml is not None:
            ml.log_metrics(metrics)
            ml.log_table(df, artifact_file="tables/errors.json")
            ml.log_artifact(str(cell / "errors.csv"), artifact_path="files")
            ml.log_artifact(str(Path(cfg.paths.policy_dir) / "chosen.json"), artifact_path="files")
        # written last: its presence marks the cell as finished
        atomic_write_text(cell / "metrics.json", json.dumps({"metrics": metrics, "config_hash": h}, indent=2, sort_keys=True))
    log.info("errors of %s seed %d:\n%s", c.method.variant, c.seed, df.to_string())
    return cell / "errors.csv"


# ------------------------------------------------------------------- claims
def evaluate_claim(relation: str, means: dict[str, float], approx: float = 1.5) -> tuple[bool, str]:
    """Check an ordering claim such as ``"lwpr ~ gwdl3 < lr, lwr"`` on ``means``.

    Groups separated by ``<`` must be ordered (every member of a group below
    every member of the next); inside a group, members joined by ``~`` must be
    within a factor ``approx`` of each other, members joined by ``,`` are free.

    Returns
    -------
    held : bool
    ours : str
        Our ordering of the named methods, e.g. ``"gwdl3 (0.0012) < lwpr (0.0031) < ..."``.
    """
    groups = [g.strip() for g in relation.split("<")]
    names_in = []
    held = True
    parsed = []
    for g in groups:
        approx_members = [m.strip() for m in re.split(r"~", g)]
        members = []
        for am in approx_members:
            members.append([x.strip() for x in am.split(",") if x.strip()])
        flat = [x for m in members for x in m]
        names_in += flat
        parsed.append((members, flat))
        for x in flat:
            if x not in means or not np.isfinite(means[x]):
                held = False
    if held:
        for members, _ in parsed:
            if len(members) > 1:
                vals = [means[m[0]] for m in members]
                if max(vals) > approx * min(vals):
                    held = False
        for (_, a), (_, b) in zip(parsed, parsed[1:]):
            if max(means[x] for x in a) >= min(means[x] for x in b):
                held = False
    ours = " < ".join(f"{n} ({means[n]:.3g})" if n in means and np.isfinite(means[n]) else f"{n} (failed)" for n in sorted(set(names_in), key=lambda n: means.get(n, np.inf) if np.isfinite(means.get(n, np.inf)) else np.inf))
    return held, ours


# ------------------------------------------------------------------ aggregate
def aggregate_generalize(cfg: DictConfig, c: LfdConfig) -> Path:
    """Study tables (mean +- sd over seeds), figures and the claims table."""
    from ..plots.sculpt import plot_generalization, plot_sweep_heatmaps, save_figure

    study_dir = Path(cfg.paths.study_dir)
    frames = []
    for v in c.study.variants:
        for s in c.study.seeds:
            p = study_dir / f"{v},seed={s}" / "errors.csv"
            if not p.exists():
                raise FileNotFoundError(f"{p} is missing: run `python -m lfd generalize study={c.study.name} {' '.join(parse_variant(v))} seed={s}` first")
            frames.append(pd.read_csv(p).assign(variant=v, seed=s))
    df = pd.concat(frames, ignore_index=True)
    g = df.groupby(["variant", "scale_n", "scale_p"], sort=False)
    summary = g.agg(
        E_n_mean=("E_n", "mean"), E_n_sd=("E_n", "std"), E_p_mean=("E_p", "mean"), E_p_sd=("E_p", "std"),
        n_ok=("status", lambda s: int((s == "ok").sum())), n_seeds=("status", "size"),
    ).reset_index()
    summary["label"] = summary.variant.map(variant_label)
    atomic_write_text(study_dir / "summary.csv", summary.to_csv(index=False, float_format="%.6g"))
    atomic_write_text(study_dir / "all_cells.csv", df.to_csv(index=False, float_format="%.8g"))
    name = c.study.table or "table"
    lines = [f"# {c.study.paper}: {c.study.name}", ""]
    single = len(c.study.scales_n) * len(c.study.scales_p) == 1
    files = [study_dir / "summary.csv"]
    claims_rows = []
    if single:
        tab = pd.DataFrame(index=["E_n", "E_p"], columns=[variant_label(v) for v in c.study.variants], dtype=object)
        for r in summary.itertuples():
            for e in ("E_n", "E_p"):
                m, sd = getattr(r, f"{e}_mean"), getattr(r, f"{e}_sd")
                cell = f"{m:.3g} ± {0.0 if not np.isfinite(sd) else sd:.2g}" if np.isfinite(m) else "diverged"
                if r.n_ok < r.n_seeds:
                    cell += f" ({r.n_seeds - r.n_ok}/{r.n_seeds} diverged)"
                tab.loc[e, r.label] = cell
        atomic_write_text(study_dir / f"{name}.csv", summary[["label", "variant", "E_n_mean", "E_n_sd", "E_p_mean", "E_p_sd", "n_ok", "n_seeds"]].to_csv(index=False, float_format="%.6g"))
        lines += [
            f"Total square tracking error [m^2] over the plan (scale_n = {c.study.scales_n[0]:g}, scale_p = {c.study.scales_p[0]:g}), "
            f"mean ± sd over seeds {list(c.study.seeds)}; hyper-parameters chosen by leave-one-demo-out CV on the training demos.",
            "",
            "## Ours",
            "",
            tab.rename_axis("error").to_markdown(),
        ]
        paper = (c.study.params or {}).get("paper")
        if paper:
            ptab = pd.DataFrame({k: v for k, v in paper.items()}, index=["E_n", "E_p"])
            lines += ["", "## Paper", "", ptab.rename_axis("error").to_markdown(floatfmt=".4g")]
        files += [study_dir / f"{name}.csv"]
        means = {e: {variant_token(r.variant): getattr(r, f"{e}_mean") for r in summary.itertuples()} for e in ("E_n", "E_p")}
        for claim in (c.study.params or {}).get("claims", []):
            held, ours = evaluate_claim(claim["relation"], means[claim["metric"]])
            claims_rows.append({"claim": claim["text"], "metric": claim["metric"], "paper": claim["relation"], "ours": ours, "held": "held" if held else "not held"})
        # Fig. 4-6 look-alike for the first seed
        s0 = c.study.seeds[0]
        execs = {}
        from ..experiments.sculpt_generalize import Execution, Plan

        plan = None
        for v in c.study.variants:
            arrs, meta = load_arrays(study_dir / f"{v},seed={s0}" / "executions.npz")
            if meta["status"][0] != "ok":
                continue
            sn, sp = arrs["scales"][0]
            x_plan = arrs["x_ref_m"] * np.array([sn, sp])
            plan = Plan(t=arrs["t_s"], x=x_plan, xd=np.zeros_like(x_plan), xdd=np.zeros_like(x_plan), scale_n=sn, scale_p=sp)
            execs[variant_label(v)] = Execution(plan=plan, f_pred=arrs["f_pred_N"][0], x_hat=arrs["x_hat_m"][0], E_n=np.nan, E_p=np.nan)
        if plan is not None:
            aligned, _ = load_arrays(Path(cfg.paths.aligned.replace(f"seed={c.seed}", f"seed={s0}")), required=("t_s", "f_N"))
            fig = plot_generalization(plan, execs, demo_forces=aligned["f_N"], demo_t=aligned["t_s"], title=f"{c.study.paper}: {c.study.name} (seed {s0})")
            files.append(save_figure(fig, study_dir / f"{name}_fig.png"))
    else:
        lines += [
            f"Sweep over scale_n ∈ {list(c.study.scales_n)} × scale_p ∈ {list(c.study.scales_p)}; mean over seeds {list(c.study.seeds)} [m^2].",
        ]
        for e in ("E_n", "E_p"):
            piv = summary.pivot_table(index="scale_n", columns="label", values=f"{e}_mean", aggfunc="mean")
            lines += ["", f"## {e}, averaged over scale_p", "", piv.to_markdown(floatfmt=".3g")]
            files.append(save_figure(plot_sweep_heatmaps(summary, f"{e}_mean", title=f"{c.study.name}: mean {e} over seeds"), study_dir / f"heatmap_{e}.png"))
        best = summary.loc[summary.groupby(["scale_n", "scale_p"])["E_n_mean"].idxmin()] if summary["E_n_mean"].notna().any() else summary.iloc[:0]
        wins = best.label.value_counts()
        lines += ["", "## Lowest E_n per plan (count of grid points)", "", wins.rename("plans won").to_frame().to_markdown()]
    if claims_rows:
        claims = pd.DataFrame(claims_rows)
        atomic_write_text(study_dir / "claims.csv", claims.to_csv(index=False))
        lines += ["", "## Claims of the paper", "", claims.to_markdown(index=False)]
        files.append(study_dir / "claims.csv")
    atomic_write_text(study_dir / f"{name}.md", "\n".join(lines) + "\n")
    files.append(study_dir / f"{name}.md")
    # study-independent names for the Snakemake report: the headline figure and table
    import shutil

    main_fig = study_dir / (f"{name}_fig.png" if single else "heatmap_E_n.png")
    if main_fig.exists():
        with atomic_path(study_dir / "figure.png") as tmp:
            shutil.copyfile(main_fig, tmp)
    else:  # every variant diverged on the first seed: say so in the figure slot
        from ..plots.sculpt import plt, save_figure as _save

        fig = plt.figure(figsize=(4, 2))
        fig.text(0.5, 0.5, "no successful execution to plot", ha="center")
        _save(fig, study_dir / "figure.png")
    if c.tracking.enabled:
        with tracking.study_parent_run(c.tracking, cfg.paths.tracking_init, c.study.name) as ml:
            ml.log_metrics({re.sub(r"[^0-9A-Za-z_\-. /]", "_", f"{e}_mean.{r.label}.sn{r.scale_n:g}.sp{r.scale_p:g}"): float(getattr(r, f"{e}_mean")) for r in summary.itertuples() for e in ("E_n", "E_p") if np.isfinite(getattr(r, f"{e}_mean"))})
            for f in files:
                ml.log_artifact(str(f), artifact_path="files")
    log.info("wrote %s", study_dir / f"{name}.md")
    return study_dir / f"{name}.md"
