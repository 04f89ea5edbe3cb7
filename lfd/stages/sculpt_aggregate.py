"""The ``aggregate`` stage of the sculpting generalisation studies (paper 000, Tables I-III, Figs. 4-6).

Reads every cell's ``errors.csv`` and ``train_mse.csv`` (``generalize``, in
:mod:`lfd.stages.sculpt_generalize`) and writes: the tables (mean +- sd over seeds,
the paper's numbers beside ours, the task outcome per variant), the claims
(``conf/claims/sculpt.yaml`` judged by :mod:`lfd.claims`; one column per medium in a
study over media), how far each plan leaves GWDL's average plan (printed), figures
(Figs. 4-6 look-alikes, sweep heat maps, errors per medium) and the MLflow parent run.
What the tables, claims and figures hold is :mod:`lfd.experiments.sculpt_report`'s:
this stage reads the files, calls it, writes what it returns and logs it.
"""

from __future__ import annotations

import itertools
import logging
import re
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from lfd.paths import parse_variant

from .. import tracking
from ..config import LfdConfig
from ..data import atomic_path, atomic_write_text, load_arrays
from ..experiments import sculpt_report as report

# the path functions live in lfd.paths (the rules call them too); importable here as before
from ..paths import aggregate_aligned_paths, cell_dir, path_for, study_cell_dirs, study_media
from .sculpt_generalize import variant_label, variant_token

log = logging.getLogger(__name__)

__all__ = [
    "aggregate_generalize",
    "aggregate_media",
    "path_for",
    "study_media",
    "aggregate_aligned_paths",
    "study_cell_dirs",
]


# ------------------------------------------------------------------ aggregate
def _load_cells(cfg: DictConfig, c: LfdConfig) -> tuple[pd.DataFrame, pd.DataFrame]:
    frames, mses = [], []
    for m, v, s, d in study_cell_dirs(cfg):
        p = d / "errors.csv"
        if not p.exists():
            med = f" sim/medium={m}" if m != str(cfg.sim.medium.name) or c.study.media else ""
            raise FileNotFoundError(
                f"{p} is missing: run `python -m lfd generalize study={c.study.name}{med} "
                f"{' '.join(parse_variant(v))} seed={s}` first"
            )
        frames.append(pd.read_csv(p).assign(medium=m, variant=v, seed=s))
        t = d / "train_mse.csv"
        if t.exists():
            mses.append(
                pd.read_csv(t)
                .melt(id_vars="direction", var_name="demo", value_name="mse_N2")
                .assign(medium=m, variant=v, seed=s)
            )
    df = pd.concat(frames, ignore_index=True)
    for col in ("dev_n", "dev_p", "plan_n_max_mm"):
        if col not in df:
            df[col] = np.nan
    df["token"] = df.variant.map(variant_token)
    df["label"] = df.variant.map(variant_label)
    return df, (pd.concat(mses, ignore_index=True) if mses else pd.DataFrame())


def _summarize_cells(study_dir: Path, df: pd.DataFrame, outcome) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The cells with their task outcome and their summary (:mod:`lfd.experiments.sculpt_report`),
    written to ``summary.csv`` and ``all_cells.csv``."""
    df = report.mark_success(df, outcome)
    summary = report.summarize(df)
    atomic_write_text(study_dir / "summary.csv", summary.to_csv(index=False, float_format="%.6g"))
    atomic_write_text(study_dir / "all_cells.csv", df.to_csv(index=False, float_format="%.8g"))
    return df, summary


def _labels(c: LfdConfig) -> list[str]:
    """The labels of the study's variants, in its order (the columns of its tables)."""
    return [variant_label(v) for v in c.study.variants]


def _load_claimset():
    from ..claims import load_claims
    from ..config import CONF_DIR

    return load_claims(CONF_DIR / report.CLAIMS_FILE)


def _execution_figure(cfg, medium: str, variants, s0: int, plan_index: int, aligned_path: str, title: str):
    """Figs. 4-6 look-alike of one plan (seed s0) or None when every variant diverged."""
    runs = {
        variant_label(v): load_arrays(cell_dir(cfg, medium=medium, variant=v, seed=s0) / "executions.npz")
        for v in variants
    }
    executed = report.plan_executions(runs, plan_index)
    if executed is None:
        return None
    aligned, _ = load_arrays(Path(aligned_path), required=("t_s", "f_N"))
    return report.execution_figure(*executed, aligned, title)


def _copy_figure(src: Path, dst: Path) -> None:
    import shutil

    if src is not None and src.exists():
        with atomic_path(dst) as tmp:
            shutil.copyfile(src, tmp)
    else:  # every variant diverged on the first seed: say so in the figure slot
        from ..plots.sculpt import plt, save_figure

        fig = plt.figure(figsize=(4, 2))
        fig.text(0.5, 0.5, "no successful execution to plot", ha="center")
        save_figure(fig, dst)


def _write_gwdl(study_dir: Path, df: pd.DataFrame, per_medium: bool, files: list) -> list[str]:
    """The GWDL diagnostics (:func:`lfd.experiments.sculpt_report.gwdl_table`) to ``gwdl_range.csv``
    (added to ``files``) and the log; their section of the page (``[]`` without a GWDL cell)."""
    gw = report.gwdl_table(df, per_medium=per_medium)
    if not len(gw):
        return []
    atomic_write_text(study_dir / "gwdl_range.csv", gw.to_csv(index=False, float_format="%.4g"))
    files.append(study_dir / "gwdl_range.csv")
    log.info(
        "GWDL: plan range against s_av's range (mean over seeds):\n%s",
        gw.to_string(index=False, float_format=lambda v: f"{v:.3g}"),
    )
    return report.gwdl_lines(gw)


def _summary_metrics(summary: pd.DataFrame, per_medium: bool) -> dict[str, float]:
    """The study run's metrics: each finite mean error, keyed ``E_n_mean.[<medium>.]<label>.sn<..>.sp<..>``."""
    return {
        tracking.metric_key(
            f"{e}_mean", *([r.medium] if per_medium else []), r.label, sn=r.scale_n, sp=r.scale_p
        ): float(getattr(r, f"{e}_mean"))
        for r in summary.itertuples()
        for e in ("E_n", "E_p")
        if np.isfinite(getattr(r, f"{e}_mean"))
    }


def _log_study_run(cfg: DictConfig, c: LfdConfig, metrics: list[dict[str, float]], files: list) -> None:
    """Log ``metrics`` (one call per dict) and ``files`` (under ``files/``) to the study's MLflow run."""
    if not c.tracking.enabled:
        return
    with tracking.study_parent_run(c.tracking, cfg.paths.tracking_init, c.study.name) as ml:
        for m in metrics:
            ml.log_metrics(m)
        for f in files:
            ml.log_artifact(str(f), artifact_path="files")


def _single_plan_files(cfg, c: LfdConfig, study_dir: Path, name: str, summary: pd.DataFrame, files: list):
    """A study of one plan: its table to ``<name>.csv`` and its execution figure to ``<name>_fig.png``
    (both added to ``files``); the headline figure (None when every variant diverged)."""
    from ..plots.sculpt import save_figure

    atomic_write_text(study_dir / f"{name}.csv", report.plan_csv(summary).to_csv(index=False, float_format="%.6g"))
    files.append(study_dir / f"{name}.csv")
    fig = _execution_figure(
        cfg,
        study_media(cfg)[0],
        c.study.variants,
        int(c.study.seeds[0]),
        0,
        aggregate_aligned_paths(cfg)[0],
        f"{c.study.paper}: {c.study.name} (seed {c.study.seeds[0]})",
    )
    if fig is None:
        return None
    main_fig = save_figure(fig, study_dir / f"{name}_fig.png")
    files.append(main_fig)
    return main_fig


def _sweep_files(c: LfdConfig, study_dir: Path, summary: pd.DataFrame, files: list) -> Path:
    """A sweep over plans: the heat maps of E_n and E_p (added to ``files``); the headline figure."""
    from ..plots.sculpt import save_figure

    for e in ("E_n", "E_p"):
        files.append(save_figure(report.sweep_heatmap(summary, e, c.study.name), study_dir / f"heatmap_{e}.png"))
    return study_dir / "heatmap_E_n.png"


def aggregate_generalize(cfg: DictConfig, c: LfdConfig) -> Path:
    """Study tables (mean +- sd over seeds), the task outcome, claims, GWDL diagnostics, figures."""
    if c.study.media:
        return aggregate_media(cfg, c)
    study_dir = Path(cfg.paths.study_dir)
    claimset = _load_claimset()
    df, _ = _load_cells(cfg, c)
    df, summary = _summarize_cells(study_dir, df, claimset.outcome)
    name = c.study.table or "table"
    single = len(c.study.scales_n) * len(c.study.scales_p) == 1
    lines = report.study_lines(c.study, summary, _labels(c), claimset.outcome)
    files = [study_dir / "summary.csv"]
    if single:
        main_fig = _single_plan_files(cfg, c, study_dir, name, summary, files)
    else:
        main_fig = _sweep_files(c, study_dir, summary, files)
    claims = report.judge_claims(df, claimset, study_media(cfg)) if single else pd.DataFrame()
    if len(claims):
        claims = claims.drop(columns="medium")
        atomic_write_text(study_dir / "claims.csv", claims.to_csv(index=False))
        files.append(study_dir / "claims.csv")
    lines += report.claims_lines(claims)
    lines += _write_gwdl(study_dir, df, False, files)
    atomic_write_text(study_dir / f"{name}.md", "\n".join(lines) + "\n")
    files.append(study_dir / f"{name}.md")
    # study-independent names for the Snakemake report: the headline figure and table
    _copy_figure(main_fig, study_dir / "figure.png")
    _log_study_run(cfg, c, [_summary_metrics(summary, per_medium=False)], files)
    if len(claims):
        log.info("claims:\n%s", claims[["claim", "held"]].to_string(index=False))
    log.info("wrote %s", study_dir / f"{name}.md")
    return study_dir / f"{name}.md"


# ------------------------------------------------------------- study over media
def _file_part(name: str) -> str:
    """``"Table II"`` -> ``"table_ii"``."""
    return re.sub(r"\W+", "_", name).strip("_").lower()


def _media_claims(study_dir: Path, c: LfdConfig, long: pd.DataFrame, media: list[str], claimset, files) -> list[str]:
    """The claims per medium to ``claims.csv``, ``claims.md`` and ``claims_detail.csv`` (added to
    ``files``; only an empty ``claims.csv`` without claims); their section of the page."""
    if not len(long):
        atomic_write_text(study_dir / "claims.csv", "claim,kind,metric,plan,paper\n")
        files.append(study_dir / "claims.csv")
        return []
    wide = report.claims_per_medium(long, media)
    atomic_write_text(study_dir / "claims.csv", wide.to_csv(index=False))
    atomic_write_text(study_dir / "claims.md", report.claims_page(wide, c.study.name, c.study.seeds, claimset))
    files.append(study_dir / "claims.md")
    atomic_write_text(study_dir / "claims_detail.csv", long.to_csv(index=False))
    files += [study_dir / "claims.csv", study_dir / "claims_detail.csv"]
    log.info("claims per medium:\n%s", wide[["claim", *[m for m in media if m in wide.columns]]].to_string(index=False))
    return report.media_claims_lines(wide, long)


def _media_table1(study_dir: Path, c: LfdConfig, mse: pd.DataFrame, media: list[str], files: list) -> list[str]:
    """Table I (LR's force estimation error per medium) to ``table1.csv``; its section of the page."""
    if not len(mse):
        return []
    t1 = report.table1(mse)
    atomic_write_text(study_dir / "table1.csv", t1.to_csv(index=False, float_format="%.6g"))
    files.append(study_dir / "table1.csv")
    return report.table1_lines(t1, media, (c.study.params or {}).get("paper_table1"))


def _media_plan_tables(cfg, c: LfdConfig, study_dir: Path, summary, tables, media, files) -> list[str]:
    """Tables II, III (one per entry of ``tables``) and their execution figures per medium (added to ``files``)."""
    from ..plots.sculpt import save_figure

    paper = (c.study.params or {}).get("paper") or {}
    s0 = int(c.study.seeds[0])
    aligned = dict(zip(media, aggregate_aligned_paths(cfg)))
    grid = list(itertools.product(c.study.scales_n, c.study.scales_p))
    lines = []
    for tname, (sn, sp) in tables.items():
        lines += report.plan_tables_lines(tname, (sn, sp), summary, media, _labels(c), paper.get(tname))
        i = next(k for k, g in enumerate(grid) if np.allclose(g, (sn, sp)))
        for m in media:
            fig = _execution_figure(cfg, m, c.study.variants, s0, i, aligned[m], f"{tname} in {m} (seed {s0})")
            if fig is not None:
                files.append(save_figure(fig, study_dir / f"{_file_part(tname)}_{m}_fig.png"))
    return lines


def aggregate_media(cfg: DictConfig, c: LfdConfig) -> Path:
    """A study over media (``study.media``): Tables I-III per medium, one claims table with a
    column per medium, the GWDL diagnostics, figures."""
    from ..plots.sculpt import save_figure

    study_dir = Path(cfg.paths.study_dir)
    claimset = _load_claimset()
    media = study_media(cfg)
    tables = report.media_tables(c.study)
    df, mse = _load_cells(cfg, c)
    df, summary = _summarize_cells(study_dir, df, claimset.outcome)
    files = [study_dir / "summary.csv", study_dir / "all_cells.csv"]
    long = report.judge_claims(df, claimset, media)
    claim_lines = _media_claims(study_dir, c, long, media, claimset, files)
    # Tables I-III and the GWDL diagnostics also go to tables.md (for the README)
    table_lines = _media_table1(study_dir, c, mse, media, files)
    table_lines += _media_plan_tables(cfg, c, study_dir, summary, tables, media, files)
    table_lines += _write_gwdl(study_dir, df, True, files)
    fig = report.media_figure(summary, tables, media, c.study.name, c.study.seeds)
    files.append(save_figure(fig, study_dir / "figure.png"))
    intro = report.media_intro(media, c.study.seeds, claimset.outcome)
    md = study_dir / f"{c.study.table or c.study.name}.md"
    atomic_write_text(md, report.media_page(c.study, intro, claim_lines, table_lines))
    atomic_write_text(study_dir / "tables.md", report.tables_page(c.study, intro, table_lines))
    files += [md, study_dir / "tables.md"]
    metrics = [_summary_metrics(summary, per_medium=True)]
    if len(long):
        metrics.append(
            {tracking.metric_key("claims_held", m): float((long[long.medium == m].held == "held").sum()) for m in media}
        )
    _log_study_run(cfg, c, metrics, files)
    log.info("wrote %s", md)
    return md
