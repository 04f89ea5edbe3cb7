"""Stages of the sculpting pipeline: synth -> align -> table1 -> aggregate.

Each stage reads its inputs from files and writes its outputs atomically; the
paths come from ``cfg.paths`` (``conf/config.yaml``), which Snakemake reads too.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from .. import paths, tracking
from ..config import CONF_DIR, LfdConfig, config_hash, flatten
from ..data import atomic_write_text, load_arrays, load_demo, save_arrays, save_demo
from ..provenance import check_made_by

log = logging.getLogger(__name__)

__all__ = ["synth_sculpt", "align", "table1", "aggregate_table1", "demo_paths", "sculpt_world"]


def demo_paths(demos_dir: str | Path, n_demos: int) -> list[Path]:
    """File names of the demos of one seed (``demo_1.npz`` .. ``demo_K.npz``)."""
    return [Path(demos_dir) / f"demo_{k + 1}.npz" for k in range(n_demos)]


def sculpt_world(c: LfdConfig):
    """The sculpting world of a config: the device and the medium chosen by ``sim/medium``."""
    from lfd.sim.sculpt.params import DeviceParams

    from ..sim.sculpt.device import SculptWorld

    return SculptWorld(DeviceParams(**vars(c.sim.device)), c.sim.medium.to_params())


def synth_sculpt(cfg: DictConfig, c: LfdConfig) -> list[Path]:
    """Record the sculpting demonstrations of one seed (+ a Fig. 2b look-alike)."""
    from ..plots.sculpt import plot_demos, save_figure
    from ..sim.sculpt.params import DemonstratorParams, SensorParams
    from ..sim.sculpt.teacher import SculptTaskParams, synthesize_demos

    t = c.task
    world = sculpt_world(c)
    task = SculptTaskParams(
        depths_m=tuple(t.depths_m),
        insertion_speeds_m_s=tuple(t.insertion_speeds_m_s),
        parallel_speeds_m_s=tuple(t.parallel_speeds_m_s),
        parallel_length_m=t.parallel_length_m,
    )
    log.info("synthesising %d sculpting demonstrations (seed %d, medium %s)", task.n_demos, c.seed, c.sim.medium.name)
    demos = synthesize_demos(
        world, task, DemonstratorParams(**vars(t.demonstrator)), SensorParams(**vars(t.sensors)), c.seed
    )
    out = demo_paths(cfg.paths.demos_dir, task.n_demos)
    for d, p in zip(demos, out):
        d.meta["config_hash"] = config_hash(cfg, ("task", "sim", "seed"))
        save_demo(p, d)
        log.info("wrote %s (%d samples, depth %.1f mm)", p, d.n_samples, 1e3 * d.meta["depth_m"])
    save_figure(
        plot_demos(demos, title=f"Sculpting demonstrations in {c.sim.medium.name} (seed {c.seed})"),
        Path(cfg.paths.demos_dir) / "demos.png",
    )
    return out


def _remake(c: LfdConfig, stage: str) -> str:
    """The command that makes a sculpting ``stage``'s product for this run's config."""
    medium = c.sim.medium.name
    return f"python -m lfd {stage} task={c.task.name} seed={c.seed} budget={c.budget.name}" + (
        f" sim/medium={medium}" if medium != "clay" else ""
    )


def check_aligned(cfg: DictConfig, c: LfdConfig, meta: dict) -> None:
    """Refuse aligned demos (``meta`` of ``paths.aligned``) made by another task, sim, seed or DTW config."""
    want = config_hash(cfg, ("task", "sim", "seed", "align"))
    check_made_by(
        cfg.paths.aligned, {"config_hash": meta.get("config_hash")}, {"config_hash": want}, _remake(c, "align")
    )


def align(cfg: DictConfig, c: LfdConfig) -> Path:
    """DTW-align the demos of one seed to the reference demo and resample them."""
    from ..align import align_demos
    from ..plots.sculpt import plot_aligned, save_figure

    n = c.task.n_demos
    files = demo_paths(cfg.paths.demos_dir, n)
    demos = [load_demo(p, kind=c.task.name) for p in files]
    want = config_hash(cfg, ("task", "sim", "seed"))
    for p, d in zip(files, demos):
        check_made_by(p, {"config_hash": d.meta.get("config_hash")}, {"config_hash": want}, _remake(c, "synth"))
    ref = c.align.reference % n if -n <= c.align.reference < n else None
    if ref is None:
        raise ValueError(f"config key align.reference = {c.align.reference} is out of range for {n} demos")
    channels = ["x_m", "xd_m_s", "xdd_m_s2", "f_N", "x_true_m", "f_true_N", "f_env_N"]
    log.info("aligning %d demos to demo %d (features %s)", n, ref + 1, list(c.align.features))
    res = align_demos(
        demos,
        reference=ref,
        features=list(c.align.features),
        channels=channels,
        window=c.align.window,
        znormalize=c.align.znormalize,
        n_samples=c.align.n_samples,
    )
    arrays = {"t_s": res.t, **{k: v for k, v in res.channels.items()}, "dtw_cost": np.asarray(res.costs, float)}
    meta = {
        "reference": ref,
        "n_demos": n,
        "features": list(c.align.features),
        "config_hash": config_hash(cfg, ("task", "sim", "seed", "align")),
    }
    out = Path(cfg.paths.aligned)
    save_arrays(out, arrays, meta)
    save_figure(
        plot_aligned(res.t, res.channels, title=f"Aligned demonstrations (seed {c.seed}, reference Demo{ref + 1})"),
        out.with_name("aligned.png"),
    )
    log.info("wrote %s (%d samples per demo)", out, res.t.shape[0])
    return out


def _paper_table(c: LfdConfig) -> pd.DataFrame | None:
    p = c.study.params.get("paper_table1") if c.study.params else None
    if not p:
        return None
    cols = [f"Demo{k + 1}" for k in range(len(p["normal"]))]
    return pd.DataFrame([p["normal"], p["parallel"]], index=["normal", "parallel"], columns=cols)


def table1(cfg: DictConfig, c: LfdConfig) -> Path:
    """Table I of one cell: MSE of the force policy on the aligned training demos."""
    from ..experiments.sculpt import make_policy
    from ..experiments.sculpt import table1 as compute_table1
    from ..plots.sculpt import plot_force_estimation, save_figure

    arrays, meta = load_arrays(cfg.paths.aligned, required=("t_s", "x_m", "xd_m_s", "xdd_m_s2", "f_N"))
    check_aligned(cfg, c, meta)
    params = dict(c.method.params)
    res = compute_table1(arrays, lambda: make_policy(c.method.name, params))
    cell_dir = Path(cfg.paths.cell_dir)
    csv = cell_dir / "table1.csv"
    atomic_write_text(csv, res.mse.to_csv(float_format="%.6g"))
    md = [
        "# Table I: mean square force estimation error [N^2]",
        "",
        f"Method {c.method.name}, seed {c.seed}.",
        "",
        res.mse.to_markdown(floatfmt=".4g"),
    ]
    paper = _paper_table(c)
    if paper is not None:
        md += ["", "Paper 000, Table I:", "", paper.to_markdown(floatfmt=".4g")]
    atomic_write_text(cell_dir / "table1.md", "\n".join(md) + "\n")
    fig = save_figure(
        plot_force_estimation(
            arrays["t_s"],
            res.targets,
            res.predictions,
            title=f"Force estimation by {c.method.name.upper()} on training data (seed {c.seed})",
        ),
        cell_dir / "fig3.png",
    )
    metrics = {f"mse_{d}_{col}": float(res.mse.loc[d, col]) for d in res.mse.index for col in res.mse.columns}
    h = config_hash(cfg)
    atomic_write_text(
        cell_dir / "metrics.json", json.dumps({"metrics": metrics, "config_hash": h}, indent=2, sort_keys=True)
    )
    _log_cell(
        cfg,
        c,
        cell=cell_dir.name,
        metrics=metrics,
        tables={"table1": res.mse.reset_index()},
        files=[csv, cell_dir / "table1.md", fig],
        h=h,
    )
    log.info("Table I (seed %d):\n%s", c.seed, res.mse.to_string(float_format=lambda v: f"{v:.4g}"))
    return csv


def _log_cell(cfg, c, cell, metrics, tables, files, h):
    info = tracking.read_init(cfg.paths.tracking_init, c.study.name) if c.tracking.enabled else {}
    with tracking.cell_run(
        c.tracking, c.study.experiment, c.study.name, cell, flatten(cfg), h, parent_run_id=info.get("parent_run_id")
    ) as ml:
        if ml is None:
            return
        ml.log_metrics(metrics)
        for name, df in tables.items():
            ml.log_table(df, artifact_file=f"tables/{name}.json")
        for f in files:
            ml.log_artifact(str(f), artifact_path="files")


def aggregate_table1(cfg: DictConfig, c: LfdConfig) -> Path:
    """Study-level Table I: mean +- sd over the study's seeds, beside the paper's."""
    frames = []
    for seed in c.study.seeds:
        for method in c.study.methods:
            p = paths.cell_dir(cfg, variant=paths.method_variant(method, CONF_DIR), seed=seed) / "table1.csv"
            if not p.exists():
                raise FileNotFoundError(f"{p} is missing: run the table1 stage for method={method} seed={seed} first")
            df = pd.read_csv(p, index_col="direction")
            df = df.reset_index().melt(id_vars="direction", var_name="demo", value_name="mse_N2")
            df["seed"], df["method"] = seed, method
            frames.append(df)
    all_df = pd.concat(frames, ignore_index=True)
    g = all_df.groupby(["method", "direction", "demo"], sort=False)["mse_N2"]
    summary = pd.DataFrame({"mean": g.mean(), "sd": g.std(ddof=1).fillna(0.0), "n_seeds": g.count()}).reset_index()
    paper = _paper_table(c)
    if paper is not None:
        summary["paper"] = [
            paper.loc[r.direction, r.demo] if r.demo in paper.columns else np.nan for r in summary.itertuples()
        ]
        summary["ratio_to_paper"] = summary["mean"] / summary["paper"]
    out_dir = Path(cfg.paths.study_dir)
    csv = out_dir / "table1.csv"
    atomic_write_text(csv, summary.to_csv(index=False, float_format="%.6g"))
    lines = [
        "# Table I: mean square force estimation error [N^2]",
        "",
        f"Mean ± sd over seeds {list(c.study.seeds)} (LR on the DTW-aligned training demos).",
    ]
    for method in c.study.methods:
        s = summary[summary.method == method]
        cols = list(dict.fromkeys(s.demo))
        tab = pd.DataFrame(index=["normal", "parallel"], columns=cols, dtype=object)
        for r in s.itertuples():
            tab.loc[r.direction, r.demo] = f"{r.mean:.4g} ± {r.sd:.2g}"
        lines += ["", f"## {method.upper()} (ours)", "", tab.rename_axis("direction").to_markdown()]
    if paper is not None:
        lines += ["", "## Paper 000, Table I", "", paper.rename_axis("direction").to_markdown(floatfmt=".4g")]
    atomic_write_text(out_dir / "table1.md", "\n".join(lines) + "\n")
    if c.tracking.enabled:
        with tracking.study_parent_run(c.tracking, cfg.paths.tracking_init, c.study.name) as ml:
            ml.log_metrics({f"mean_mse_{r.method}_{r.direction}_{r.demo}": float(r.mean) for r in summary.itertuples()})
            # log_table appends to an existing artifact: the parent run gets
            # overwrite-safe files instead (the cell runs carry MLflow tables).
            ml.log_artifact(str(csv), artifact_path="files")
            ml.log_artifact(str(out_dir / "table1.md"), artifact_path="files")
    log.info("study Table I written to %s", csv)
    return csv
