"""The ``aggregate`` stage of the sculpting generalisation studies (paper 000, Tables I-III, Figs. 4-6).

Reads every cell's ``errors.csv`` and ``train_mse.csv`` (``generalize``, in
:mod:`lfd.stages.sculpt_generalize`) and writes: the tables (mean +- sd over seeds,
the paper's numbers beside ours, the task outcome per variant), the claims
(``conf/claims/sculpt.yaml`` judged by :mod:`lfd.claims`; one column per medium in a
study over media), how far each plan leaves GWDL's average plan (printed), figures
(Figs. 4-6 look-alikes, sweep heat maps, errors per medium) and the MLflow parent run.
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
CLAIMS_FILE = "claims/sculpt.yaml"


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


def _summarize(df: pd.DataFrame, outcome) -> pd.DataFrame:
    from ..claims import task_success

    df["success"] = [task_success(r.status, r.dev_n, r.dev_p, outcome) for r in df.itertuples()]
    g = df.groupby(["medium", "variant", "scale_n", "scale_p"], sort=False)
    summary = g.agg(
        E_n_mean=("E_n", "mean"),
        E_n_sd=("E_n", "std"),
        E_p_mean=("E_p", "mean"),
        E_p_sd=("E_p", "std"),
        dev_n_median=("dev_n", "median"),
        dev_p_median=("dev_p", "median"),
        n_ok=("status", lambda s: int((s == "ok").sum())),
        n_success=("success", "sum"),
        n_seeds=("status", "size"),
    ).reset_index()
    summary["n_success"] = summary["n_success"].astype(int)
    summary["label"] = summary.variant.map(variant_label)
    return summary


def _plan_table(s: pd.DataFrame, variants) -> pd.DataFrame:
    """E_n, E_p (mean ± sd) and the task outcome of one plan (and medium), one column per variant."""
    tab = pd.DataFrame(index=["E_n", "E_p", "task done"], columns=[variant_label(v) for v in variants], dtype=object)
    for r in s.itertuples():
        for e in ("E_n", "E_p"):
            m, sd = getattr(r, f"{e}_mean"), getattr(r, f"{e}_sd")
            cell = f"{m:.3g} ± {0.0 if not np.isfinite(sd) else sd:.2g}" if np.isfinite(m) else "diverged"
            if r.n_ok < r.n_seeds:
                cell += f" ({r.n_seeds - r.n_ok}/{r.n_seeds} diverged)"
            tab.loc[e, r.label] = cell
        tab.loc["task done", r.label] = f"{r.n_success}/{r.n_seeds}"
    return tab.rename_axis("error")


def _paper_of(claim: dict) -> str:
    if claim["kind"] == "ordering":
        return claim["relation"]
    if claim["kind"] == "similar":
        return " ~ ".join(claim["methods"])
    return f"{claim['kind']}: {', '.join(claim['methods'])} ({claim['direction']})"


def _judge_claims(df: pd.DataFrame, claimset, media: list[str]) -> pd.DataFrame:
    from ..claims import held_label, judge_claim

    rows = []
    plans = df[["scale_n", "scale_p"]].drop_duplicates().itertuples(index=False)
    for sn, sp in plans:
        for claim in claimset.for_plan(sn, sp):
            for m in media:
                cells = df[(df.medium == m) & np.isclose(df.scale_n, sn) & np.isclose(df.scale_p, sp)]
                held, ours = judge_claim(claim, cells, claimset)
                rows.append(
                    {
                        "claim": claim["text"],
                        "kind": claim["kind"],
                        "metric": claim.get("metric", "task outcome"),
                        "plan": f"scale_n={sn:g}, scale_p={sp:g}",
                        "paper": _paper_of(claim),
                        "medium": m,
                        "ours": ours,
                        "held": held_label(held),
                    }
                )
    return pd.DataFrame(rows)


GWDL_COLUMNS = {
    "plan_n_max_mm": "plan depth max [mm]",
    "sav_n_max_mm": "s_av depth max [mm]",
    "beyond_n": "plan samples deeper than s_av [%]",
    "gap_n_mm": "largest eq. 12 depth gap [mm]",
    "plan_p_max_mm": "plan x_p max [mm]",
    "sav_p_max_mm": "s_av x_p max [mm]",
    "dw1_over_w_xn": "Δw1/w, x_n slope (normal)",
}


def _gwdl_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per medium and plan, how far the plan leaves GWDL's average plan s_av (mean over seeds)."""
    g = df[df.token.str.startswith("gwdl") & df.plan_n_max_mm.notna()]
    if not len(g):
        return pd.DataFrame()
    cols = [k for k in GWDL_COLUMNS if k in g]
    out = g.groupby(["medium", "scale_n", "scale_p"], sort=False)[cols].mean().reset_index()
    for k in ("beyond_n",):
        out[k] = 100 * out[k]
    out.insert(5, "plan / s_av depth", out["plan_n_max_mm"] / out["sav_n_max_mm"])
    return out.rename(columns=GWDL_COLUMNS)


def _load_claimset():
    from ..claims import load_claims
    from ..config import CONF_DIR

    return load_claims(CONF_DIR / CLAIMS_FILE)


def _execution_figure(cfg, medium: str, variants, s0: int, plan_index: int, aligned_path: str, title: str):
    """Figs. 4-6 look-alike of one plan (seed s0) or None when every variant diverged."""
    from ..experiments.sculpt_generalize import Execution, Plan
    from ..plots.sculpt import plot_generalization

    execs, plan = {}, None
    for v in variants:
        d = cell_dir(cfg, medium=medium, variant=v, seed=s0)
        arrs, meta = load_arrays(d / "executions.npz")
        if meta["status"][plan_index] != "ok":
            continue
        sn, sp = arrs["scales"][plan_index]
        x_plan = arrs["x_ref_m"] * np.array([sn, sp])
        plan = Plan(
            t=arrs["t_s"], x=x_plan, xd=np.zeros_like(x_plan), xdd=np.zeros_like(x_plan), scale_n=sn, scale_p=sp
        )
        execs[variant_label(v)] = Execution(
            plan=plan, f_pred=arrs["f_pred_N"][plan_index], x_hat=arrs["x_hat_m"][plan_index], E_n=np.nan, E_p=np.nan
        )
    if plan is None:
        return None
    aligned, _ = load_arrays(Path(aligned_path), required=("t_s", "f_N"))
    return plot_generalization(plan, execs, demo_forces=aligned["f_N"], demo_t=aligned["t_s"], title=title)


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


def aggregate_generalize(cfg: DictConfig, c: LfdConfig) -> Path:
    """Study tables (mean +- sd over seeds), the task outcome, claims, GWDL diagnostics, figures."""
    if c.study.media:
        return aggregate_media(cfg, c)
    from ..plots.sculpt import plot_sweep_heatmaps, save_figure

    study_dir = Path(cfg.paths.study_dir)
    claimset = _load_claimset()
    df, _ = _load_cells(cfg, c)
    media = study_media(cfg)
    summary = _summarize(df, claimset.outcome)
    atomic_write_text(study_dir / "summary.csv", summary.to_csv(index=False, float_format="%.6g"))
    atomic_write_text(study_dir / "all_cells.csv", df.to_csv(index=False, float_format="%.8g"))
    name = c.study.table or "table"
    lines = [f"# {c.study.paper}: {c.study.name}", ""]
    single = len(c.study.scales_n) * len(c.study.scales_p) == 1
    files = [study_dir / "summary.csv"]
    tol = claimset.outcome
    outcome_note = (
        f"*task done*: seeds whose execution did not diverge and stayed within {100 * tol.depth_tol:g} % of the "
        "plan's depth "
        f"and {100 * tol.parallel_tol:g} % of its parallel length at every sample (`conf/{CLAIMS_FILE}`)."
    )
    main_fig = None
    if single:
        atomic_write_text(
            study_dir / f"{name}.csv",
            summary[
                ["label", "variant", "E_n_mean", "E_n_sd", "E_p_mean", "E_p_sd", "n_ok", "n_success", "n_seeds"]
            ].to_csv(index=False, float_format="%.6g"),
        )
        lines += [
            f"Total square tracking error [m^2] over the plan (scale_n = {c.study.scales_n[0]:g}, scale_p = "
            f"{c.study.scales_p[0]:g}), "
            f"mean ± sd over seeds {list(c.study.seeds)}; hyper-parameters chosen by leave-one-demo-out CV on the "
            "training demos; " + outcome_note,
            "",
            "## Ours",
            "",
            _plan_table(summary, c.study.variants).to_markdown(),
        ]
        paper = (c.study.params or {}).get("paper")
        if paper:
            ptab = pd.DataFrame({k: v for k, v in paper.items()}, index=["E_n", "E_p"])
            lines += ["", "## Paper", "", ptab.rename_axis("error").to_markdown(floatfmt=".4g")]
        files += [study_dir / f"{name}.csv"]
        fig = _execution_figure(
            cfg,
            media[0],
            c.study.variants,
            int(c.study.seeds[0]),
            0,
            aggregate_aligned_paths(cfg)[0],
            f"{c.study.paper}: {c.study.name} (seed {c.study.seeds[0]})",
        )
        if fig is not None:
            main_fig = save_figure(fig, study_dir / f"{name}_fig.png")
            files.append(main_fig)
    else:
        lines += [
            f"Sweep over scale_n ∈ {list(c.study.scales_n)} × scale_p ∈ {list(c.study.scales_p)}; mean over seeds "
            f"{list(c.study.seeds)} [m^2].",
        ]
        for e in ("E_n", "E_p"):
            piv = summary.pivot_table(index="scale_n", columns="label", values=f"{e}_mean", aggfunc="mean")
            lines += ["", f"## {e}, averaged over scale_p", "", piv.to_markdown(floatfmt=".3g")]
            files.append(
                save_figure(
                    plot_sweep_heatmaps(summary, f"{e}_mean", title=f"{c.study.name}: mean {e} over seeds"),
                    study_dir / f"heatmap_{e}.png",
                )
            )
        best = (
            summary.loc[summary.groupby(["scale_n", "scale_p"])["E_n_mean"].idxmin()]
            if summary["E_n_mean"].notna().any()
            else summary.iloc[:0]
        )
        wins = best.label.value_counts()
        lines += [
            "",
            "## Lowest E_n per plan (count of grid points)",
            "",
            wins.rename("plans won").to_frame().to_markdown(),
        ]
        done = summary.pivot_table(index="scale_n", columns="label", values="n_success", aggfunc="sum")
        lines += [
            "",
            f"## Task done, seeds summed over scale_p (of {len(c.study.seeds) * len(c.study.scales_p)})",
            "",
            outcome_note,
            "",
            done.to_markdown(),
        ]
        main_fig = study_dir / "heatmap_E_n.png"
    claims = _judge_claims(df, claimset, media) if single else pd.DataFrame()
    if len(claims):
        claims = claims.drop(columns="medium")
        atomic_write_text(study_dir / "claims.csv", claims.to_csv(index=False))
        lines += [
            "",
            "## Claims of the paper",
            "",
            claims[["claim", "kind", "metric", "paper", "ours", "held"]].to_markdown(index=False),
        ]
        files.append(study_dir / "claims.csv")
    gw = _gwdl_table(df)
    if len(gw):
        gw = gw.drop(columns="medium")
        atomic_write_text(study_dir / "gwdl_range.csv", gw.to_csv(index=False, float_format="%.4g"))
        lines += [
            "",
            "## GWDL: the plan against the average demonstrated plan s_av (eq. 10, 12), mean over seeds",
            "",
            gw.to_markdown(index=False, floatfmt=".3g"),
        ]
        log.info(
            "GWDL: plan range against s_av's range (mean over seeds):\n%s",
            gw.to_string(index=False, float_format=lambda v: f"{v:.3g}"),
        )
        files.append(study_dir / "gwdl_range.csv")
    atomic_write_text(study_dir / f"{name}.md", "\n".join(lines) + "\n")
    files.append(study_dir / f"{name}.md")
    # study-independent names for the Snakemake report: the headline figure and table
    _copy_figure(main_fig, study_dir / "figure.png")
    if c.tracking.enabled:
        with tracking.study_parent_run(c.tracking, cfg.paths.tracking_init, c.study.name) as ml:
            ml.log_metrics(
                {
                    re.sub(r"[^0-9A-Za-z_\-. /]", "_", f"{e}_mean.{r.label}.sn{r.scale_n:g}.sp{r.scale_p:g}"): float(
                        getattr(r, f"{e}_mean")
                    )
                    for r in summary.itertuples()
                    for e in ("E_n", "E_p")
                    if np.isfinite(getattr(r, f"{e}_mean"))
                }
            )
            for f in files:
                ml.log_artifact(str(f), artifact_path="files")
    if len(claims):
        log.info("claims:\n%s", claims[["claim", "held"]].to_string(index=False))
    log.info("wrote %s", study_dir / f"{name}.md")
    return study_dir / f"{name}.md"


# ------------------------------------------------------------- study over media
def _media_tables(c: LfdConfig) -> dict[str, tuple[float, float]]:
    """Paper tables of a study over media: name -> plan (``study.params.tables``)."""
    tables = {str(k): (float(v[0]), float(v[1])) for k, v in ((c.study.params or {}).get("tables") or {}).items()}
    grid = set(itertools.product(map(float, c.study.scales_n), map(float, c.study.scales_p)))
    for k, plan in tables.items():
        if not any(np.allclose(plan, g) for g in grid):
            raise ValueError(
                f"config key study.params.tables.{k} = {list(plan)} is not a plan of the study's grid {sorted(grid)}"
            )
    if not tables:
        tables = {f"plan sn{sn:g} sp{sp:g}": (sn, sp) for sn, sp in sorted(grid)}
    return tables


def _file_part(name: str) -> str:
    """``"Table II"`` -> ``"table_ii"``."""
    return re.sub(r"\W+", "_", name).strip("_").lower()


def aggregate_media(cfg: DictConfig, c: LfdConfig) -> Path:
    """A study over media (``study.media``): Tables I-III per medium, one claims table with a
    column per medium, the GWDL diagnostics, figures."""
    from ..plots.sculpt import plot_media_errors, save_figure

    study_dir = Path(cfg.paths.study_dir)
    claimset = _load_claimset()
    media = study_media(cfg)
    tables = _media_tables(c)
    df, mse = _load_cells(cfg, c)
    summary = _summarize(df, claimset.outcome)
    atomic_write_text(study_dir / "summary.csv", summary.to_csv(index=False, float_format="%.6g"))
    atomic_write_text(study_dir / "all_cells.csv", df.to_csv(index=False, float_format="%.8g"))
    files = [study_dir / "summary.csv", study_dir / "all_cells.csv"]
    params = c.study.params or {}
    tol = claimset.outcome
    seeds = list(c.study.seeds)
    lines = [
        f"# {c.study.paper}: {c.study.name}",
        "",
        f"Media {media} (conf/sim/medium/), seeds {seeds} each; every medium has its own demonstrations, "
        "DTW alignment, CV-chosen policies and executions. Errors are total square tracking errors [m^2], mean ± sd "
        "over seeds; "
        f"*task done*: seeds whose execution did not diverge and stayed within {100 * tol.depth_tol:g} % of the "
        "plan's depth and "
        f"{100 * tol.parallel_tol:g} % of its parallel length at every sample (`conf/{CLAIMS_FILE}`).",
    ]
    # claims: one column per medium
    long = _judge_claims(df, claimset, media)
    if len(long):
        wide = long.pivot_table(
            index=["claim", "kind", "metric", "plan", "paper"],
            columns="medium",
            values="held",
            aggfunc="first",
            sort=False,
        )
        wide = wide[[m for m in media if m in wide.columns]].reset_index()
        wide.columns.name = None
        atomic_write_text(study_dir / "claims.csv", wide.to_csv(index=False))
        atomic_write_text(
            study_dir / "claims.md",
            "\n".join(
                [
                    f"# Claims of paper 000 per medium ({c.study.name})",
                    "",
                    f'Seeds {seeds} per medium; orderings on mean errors, "≈" within {100 * claimset.similar.rtol:g} '
                    "% or "
                    f"{claimset.similar.z:g} standard errors of the seeds' spread, fails/succeeds on the task "
                    "outcome of a majority of seeds "
                    f"(diverged, or beyond {100 * tol.depth_tol:g} % of the plan's depth / "
                    f"{100 * tol.parallel_tol:g} % of its length); "
                    "the numbers behind each verdict are in `claims_detail.csv` and `sculpt_media.md`.",
                    "",
                    wide.drop(columns=["metric", "plan"]).to_markdown(index=False),
                ]
            )
            + "\n",
        )
        files.append(study_dir / "claims.md")
        atomic_write_text(study_dir / "claims_detail.csv", long.to_csv(index=False))
        files += [study_dir / "claims.csv", study_dir / "claims_detail.csv"]
        lines += [
            "",
            "## Claims of the paper, per medium",
            "",
            wide.drop(columns=["metric", "plan"]).to_markdown(index=False),
            "",
            "What we measured (`claims_detail.csv`):",
            "",
            long[["claim", "medium", "ours"]].to_markdown(index=False),
        ]
        log.info(
            "claims per medium:\n%s", wide[["claim", *[m for m in media if m in wide.columns]]].to_string(index=False)
        )
    else:
        atomic_write_text(study_dir / "claims.csv", "claim,kind,metric,plan,paper\n")
        files.append(study_dir / "claims.csv")
    # Table I: LR's force estimation error on the training demos, per medium
    t_start = len(lines)  # Tables I-III and the GWDL diagnostics also go to tables.md (for the README)
    if len(mse):
        g = mse.groupby(["medium", "variant", "direction", "demo"], sort=False)["mse_N2"]
        t1 = pd.DataFrame({"mean": g.mean(), "sd": g.std(ddof=1).fillna(0.0), "n_seeds": g.count()}).reset_index()
        atomic_write_text(study_dir / "table1.csv", t1.to_csv(index=False, float_format="%.6g"))
        files.append(study_dir / "table1.csv")
        lr = t1[t1.variant == "method=lr"]
        if len(lr):
            lines += ["", "## Table I: LR's mean square force error on the training demos [N^2]", ""]
            tab = pd.DataFrame(
                index=[f"{m}: {d}" for m in media for d in ("normal", "parallel")],
                columns=list(dict.fromkeys(lr.demo)),
                dtype=object,
            )
            for r in lr.itertuples():
                tab.loc[f"{r.medium}: {r.direction}", r.demo] = f"{r.mean:.4g} ± {r.sd:.2g}"
            lines += [tab.rename_axis("medium: direction").to_markdown()]
            p1 = params.get("paper_table1")
            if p1:
                ptab = pd.DataFrame(
                    [p1["normal"], p1["parallel"]],
                    index=["normal", "parallel"],
                    columns=[f"Demo{k + 1}" for k in range(len(p1["normal"]))],
                )
                lines += ["", "Paper 000, Table I:", "", ptab.rename_axis("direction").to_markdown(floatfmt=".4g")]
    # Tables II, III: per medium
    paper = params.get("paper") or {}
    s0 = int(seeds[0])
    aligned = dict(zip(media, aggregate_aligned_paths(cfg)))
    grid = list(itertools.product(c.study.scales_n, c.study.scales_p))
    for tname, (sn, sp) in tables.items():
        lines += ["", f"## {tname} (scale_n = {sn:g}, scale_p = {sp:g}) [m^2]", ""]
        tabs = []
        for m in media:
            s = summary[(summary.medium == m) & np.isclose(summary.scale_n, sn) & np.isclose(summary.scale_p, sp)]
            t = _plan_table(s, c.study.variants)
            t.index = [f"{m}: {r}" for r in t.index]
            tabs.append(t)
        lines += [pd.concat(tabs).rename_axis("medium: error").to_markdown()]
        for m in media:
            i = next(k for k, g in enumerate(grid) if np.allclose(g, (sn, sp)))
            fig = _execution_figure(cfg, m, c.study.variants, s0, i, aligned[m], f"{tname} in {m} (seed {s0})")
            if fig is not None:
                files.append(save_figure(fig, study_dir / f"{_file_part(tname)}_{m}_fig.png"))
        if tname in paper:
            ptab = pd.DataFrame(dict(paper[tname]), index=["E_n", "E_p"])
            lines += ["", f"Paper 000, {tname}:", "", ptab.rename_axis("error").to_markdown(floatfmt=".4g")]
    gw = _gwdl_table(df)
    if len(gw):
        atomic_write_text(study_dir / "gwdl_range.csv", gw.to_csv(index=False, float_format="%.4g"))
        files.append(study_dir / "gwdl_range.csv")
        lines += [
            "",
            "## GWDL: the plan against the average demonstrated plan s_av (eq. 10, 12), mean over seeds",
            "",
            gw.to_markdown(index=False, floatfmt=".3g"),
        ]
        log.info(
            "GWDL: plan range against s_av's range (mean over seeds):\n%s",
            gw.to_string(index=False, float_format=lambda v: f"{v:.3g}"),
        )
    fig = save_figure(
        plot_media_errors(
            summary, tables, media, title=f"{c.study.name}: tracking errors per medium (mean ± sd over seeds {seeds})"
        ),
        study_dir / "figure.png",
    )
    files.append(fig)
    md = study_dir / f"{c.study.table or c.study.name}.md"
    atomic_write_text(md, "\n".join(lines) + "\n")
    atomic_write_text(
        study_dir / "tables.md",
        "\n".join([f"# {c.study.paper}: {c.study.name}, tables", "", lines[2], *lines[t_start:]]) + "\n",
    )
    files += [md, study_dir / "tables.md"]
    if c.tracking.enabled:
        with tracking.study_parent_run(c.tracking, cfg.paths.tracking_init, c.study.name) as ml:
            ml.log_metrics(
                {
                    re.sub(
                        r"[^0-9A-Za-z_\-. /]", "_", f"{e}_mean.{r.medium}.{r.label}.sn{r.scale_n:g}.sp{r.scale_p:g}"
                    ): float(getattr(r, f"{e}_mean"))
                    for r in summary.itertuples()
                    for e in ("E_n", "E_p")
                    if np.isfinite(getattr(r, f"{e}_mean"))
                }
            )
            if len(long):
                ml.log_metrics(
                    {
                        re.sub(r"[^0-9A-Za-z_\-. /]", "_", f"claims_held.{m}"): float(
                            (long[long.medium == m].held == "held").sum()
                        )
                        for m in media
                    }
                )
            for f in files:
                ml.log_artifact(str(f), artifact_path="files")
    log.info("wrote %s", md)
    return md
