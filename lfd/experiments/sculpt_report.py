"""The report of a sculpting generalisation study (paper 000, Tables I-III, Figs. 4-6): tables, claims, figures.

Plain functions on the study's cells and their summary; they return DataFrames, markdown lines
and figures, and read or write no file. The ``aggregate`` stage
(:mod:`lfd.stages.sculpt_aggregate`) reads every cell's ``errors.csv`` and ``train_mse.csv``,
calls them and writes what they return, as :mod:`lfd.experiments.deformable_report` does for the
deformable studies.

The cells (``cells`` below) are one row per cell and plan: the columns of ``errors.csv``
(``scale_n``, ``scale_p``, ``E_n``, ``E_p``, ``status``, ``dev_n``, ``dev_p``, the GWDL
diagnostics ``plan_n_max_mm``, ...) and ``medium``, ``variant``, ``seed``, ``token`` (the name
claims use, ``gwdl3``) and ``label`` (the name tables use, ``GWDL-3``). The summary
(:func:`summarize`) is one row per medium, variant and plan.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

__all__ = [
    "CLAIMS_FILE",
    "GWDL_COLUMNS",
    "mark_success",
    "summarize",
    "plan_table",
    "outcome_note",
    "study_lines",
    "single_plan_lines",
    "sweep_lines",
    "plans_won",
    "plan_csv",
    "sweep_heatmap",
    "judge_claims",
    "claims_lines",
    "gwdl_table",
    "gwdl_lines",
    "media_tables",
    "media_intro",
    "claims_per_medium",
    "claims_page",
    "media_claims_lines",
    "table1",
    "table1_lines",
    "plan_tables_lines",
    "media_page",
    "tables_page",
    "media_figure",
    "plan_executions",
    "execution_figure",
]

#: The claims of paper 000 and the task outcome's tolerances, under ``conf/``.
CLAIMS_FILE = "claims/sculpt.yaml"

#: GWDL diagnostics of the cells (``errors.csv``) -> their column in the GWDL table.
GWDL_COLUMNS = {
    "plan_n_max_mm": "plan depth max [mm]",
    "sav_n_max_mm": "s_av depth max [mm]",
    "beyond_n": "plan samples deeper than s_av [%]",
    "gap_n_mm": "largest eq. 12 depth gap [mm]",
    "plan_p_max_mm": "plan x_p max [mm]",
    "sav_p_max_mm": "s_av x_p max [mm]",
    "dw1_over_w_xn": "Δw1/w, x_n slope (normal)",
}


# ------------------------------------------------------------------ the summary
def mark_success(cells: pd.DataFrame, outcome) -> pd.DataFrame:
    """``cells`` with the column ``success``: the task done (:func:`lfd.claims.task_success`, ``outcome``
    the claims file's :class:`lfd.claims.OutcomeTolerance`)."""
    from ..claims import task_success

    return cells.assign(success=[task_success(r.status, r.dev_n, r.dev_p, outcome) for r in cells.itertuples()])


def summarize(cells: pd.DataFrame) -> pd.DataFrame:
    """Per medium, variant and plan (in order of appearance): mean and sd of E_n, E_p over the seeds,
    the median deviations, the seeds that did not diverge (``n_ok``), did the task (``n_success``,
    from :func:`mark_success`) and ran (``n_seeds``), and the variant's ``label``."""
    g = cells.groupby(["medium", "variant", "scale_n", "scale_p"], sort=False)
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
    summary["label"] = summary.variant.map(dict(zip(cells.variant, cells.label)))
    return summary


def plan_table(s: pd.DataFrame, labels: Sequence[str]) -> pd.DataFrame:
    """E_n, E_p (mean ± sd) and the task outcome of one plan (and medium), one column per label.

    ``s`` holds the summary rows of that plan (:func:`summarize`); ``labels`` are the columns, in
    order (a variant without a row stays empty).
    """
    tab = pd.DataFrame(index=["E_n", "E_p", "task done"], columns=list(labels), dtype=object)
    for r in s.itertuples():
        for e in ("E_n", "E_p"):
            m, sd = getattr(r, f"{e}_mean"), getattr(r, f"{e}_sd")
            cell = f"{m:.3g} ± {0.0 if not np.isfinite(sd) else sd:.2g}" if np.isfinite(m) else "diverged"
            if r.n_ok < r.n_seeds:
                cell += f" ({r.n_seeds - r.n_ok}/{r.n_seeds} diverged)"
            tab.loc[e, r.label] = cell
        tab.loc["task done", r.label] = f"{r.n_success}/{r.n_seeds}"
    return tab.rename_axis("error")


def outcome_note(tol) -> str:
    """What *task done* means, with the claims file's tolerances ``tol`` (an :class:`lfd.claims.OutcomeTolerance`)."""
    return (
        f"*task done*: seeds whose execution did not diverge and stayed within {100 * tol.depth_tol:g} % of the "
        "plan's depth "
        f"and {100 * tol.parallel_tol:g} % of its parallel length at every sample (`conf/{CLAIMS_FILE}`)."
    )


# ------------------------------------------------------- a study of one medium
def study_lines(study, summary: pd.DataFrame, labels: Sequence[str], tol) -> list[str]:
    """The page of a study of one medium up to its claims: the title, then the table of its one plan
    (:func:`single_plan_lines`) or the sweep over its grid (:func:`sweep_lines`).

    ``study`` is an :class:`lfd.config.StudyConfig` (``paper``, ``name``, ``seeds``, ``scales_n``,
    ``scales_p``, ``params``); ``labels`` the variants' labels in the study's order.
    """
    note = outcome_note(tol)
    lines = [f"# {study.paper}: {study.name}", ""]
    if len(study.scales_n) * len(study.scales_p) == 1:
        return lines + single_plan_lines(study, summary, labels, note)
    return lines + sweep_lines(study, summary, note)


def single_plan_lines(study, summary: pd.DataFrame, labels: Sequence[str], note: str) -> list[str]:
    """The errors of a study's one plan (:func:`plan_table`) and, if the study has them, the paper's."""
    lines = [
        f"Total square tracking error [m^2] over the plan (scale_n = {study.scales_n[0]:g}, scale_p = "
        f"{study.scales_p[0]:g}), "
        f"mean ± sd over seeds {list(study.seeds)}; hyper-parameters chosen by leave-one-demo-out CV on the "
        "training demos; " + note,
        "",
        "## Ours",
        "",
        plan_table(summary, labels).to_markdown(),
    ]
    paper = (study.params or {}).get("paper")
    if paper:
        ptab = pd.DataFrame({k: v for k, v in paper.items()}, index=["E_n", "E_p"])
        lines += ["", "## Paper", "", ptab.rename_axis("error").to_markdown(floatfmt=".4g")]
    return lines


def plans_won(summary: pd.DataFrame) -> pd.Series:
    """How many plans of the grid each label has the lowest mean E_n on (plans where every variant
    diverged count for none), most first."""
    best = (
        summary.loc[summary.groupby(["scale_n", "scale_p"])["E_n_mean"].idxmin()]
        if summary["E_n_mean"].notna().any()
        else summary.iloc[:0]
    )
    return best.label.value_counts()


def sweep_lines(study, summary: pd.DataFrame, note: str) -> list[str]:
    """A sweep over plans: mean E_n and E_p per scale_n (averaged over scale_p), the plans each
    variant wins, and the seeds that did the task."""
    lines = [
        f"Sweep over scale_n ∈ {list(study.scales_n)} × scale_p ∈ {list(study.scales_p)}; mean over seeds "
        f"{list(study.seeds)} [m^2].",
    ]
    for e in ("E_n", "E_p"):
        piv = summary.pivot_table(index="scale_n", columns="label", values=f"{e}_mean", aggfunc="mean")
        lines += ["", f"## {e}, averaged over scale_p", "", piv.to_markdown(floatfmt=".3g")]
    lines += [
        "",
        "## Lowest E_n per plan (count of grid points)",
        "",
        plans_won(summary).rename("plans won").to_frame().to_markdown(),
    ]
    done = summary.pivot_table(index="scale_n", columns="label", values="n_success", aggfunc="sum")
    lines += [
        "",
        f"## Task done, seeds summed over scale_p (of {len(study.seeds) * len(study.scales_p)})",
        "",
        note,
        "",
        done.to_markdown(),
    ]
    return lines


def plan_csv(summary: pd.DataFrame) -> pd.DataFrame:
    """The study table of one plan as its ``<table>.csv`` holds it."""
    return summary[["label", "variant", "E_n_mean", "E_n_sd", "E_p_mean", "E_p_sd", "n_ok", "n_success", "n_seeds"]]


def sweep_heatmap(summary: pd.DataFrame, e: str, study_name: str):
    """The heat maps of the mean error ``e`` (``E_n`` or ``E_p``) over a sweep's grid, one per variant."""
    from ..plots.sculpt import plot_sweep_heatmaps

    return plot_sweep_heatmaps(summary, f"{e}_mean", title=f"{study_name}: mean {e} over seeds")


# ------------------------------------------------------------------ the claims
def _paper_of(claim: Mapping) -> str:
    """What the paper says, in the claims file's notation."""
    if claim["kind"] == "ordering":
        return claim["relation"]
    if claim["kind"] == "similar":
        return " ~ ".join(claim["methods"])
    return f"{claim['kind']}: {', '.join(claim['methods'])} ({claim['direction']})"


def judge_claims(cells: pd.DataFrame, claimset, media: Sequence[str]) -> pd.DataFrame:
    """Every claim of ``claimset`` about a plan the cells ran, judged per medium (:func:`lfd.claims.judge_claim`).

    One row per plan, claim and medium: ``claim``, ``kind``, ``metric``, ``plan``, ``paper``,
    ``medium``, ``ours`` (the numbers behind the verdict), ``held``.
    """
    from ..claims import held_label, judge_claim

    rows = []
    plans = cells[["scale_n", "scale_p"]].drop_duplicates().itertuples(index=False)
    for sn, sp in plans:
        for claim in claimset.for_plan(sn, sp):
            for m in media:
                sub = cells[(cells.medium == m) & np.isclose(cells.scale_n, sn) & np.isclose(cells.scale_p, sp)]
                held, ours = judge_claim(claim, sub, claimset)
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


def claims_lines(claims: pd.DataFrame) -> list[str]:
    """The section "Claims of the paper" of a study of one medium (``[]`` without claims)."""
    if not len(claims):
        return []
    return [
        "",
        "## Claims of the paper",
        "",
        claims[["claim", "kind", "metric", "paper", "ours", "held"]].to_markdown(index=False),
    ]


# ----------------------------------------------------------- GWDL diagnostics
def gwdl_table(cells: pd.DataFrame, per_medium: bool = True) -> pd.DataFrame:
    """Per medium (``per_medium``, else the column goes) and plan, how far the plan leaves GWDL's
    average plan s_av: the mean over seeds of the GWDL cells' diagnostics (:data:`GWDL_COLUMNS`) and
    the ratio of the depths. Empty without a GWDL cell."""
    g = cells[cells.token.str.startswith("gwdl") & cells.plan_n_max_mm.notna()]
    if not len(g):
        return pd.DataFrame()
    cols = [k for k in GWDL_COLUMNS if k in g]
    out = g.groupby(["medium", "scale_n", "scale_p"], sort=False)[cols].mean().reset_index()
    for k in ("beyond_n",):
        out[k] = 100 * out[k]
    out.insert(5, "plan / s_av depth", out["plan_n_max_mm"] / out["sav_n_max_mm"])
    out = out.rename(columns=GWDL_COLUMNS)
    return out if per_medium else out.drop(columns="medium")


def gwdl_lines(gw: pd.DataFrame) -> list[str]:
    """The section of the GWDL table ``gw`` (:func:`gwdl_table`) on a study's page (``[]`` when empty)."""
    if not len(gw):
        return []
    return [
        "",
        "## GWDL: the plan against the average demonstrated plan s_av (eq. 10, 12), mean over seeds",
        "",
        gw.to_markdown(index=False, floatfmt=".3g"),
    ]


# ------------------------------------------------------------ a study over media
def media_tables(study) -> dict[str, tuple[float, float]]:
    """Paper tables of a study over media: name -> plan (``study.params.tables``; default one per plan).

    Raises
    ------
    ValueError
        A table's plan is not on the study's grid.
    """
    tables = {str(k): (float(v[0]), float(v[1])) for k, v in ((study.params or {}).get("tables") or {}).items()}
    grid = set(itertools.product(map(float, study.scales_n), map(float, study.scales_p)))
    for k, plan in tables.items():
        if not any(np.allclose(plan, g) for g in grid):
            raise ValueError(
                f"config key study.params.tables.{k} = {list(plan)} is not a plan of the study's grid {sorted(grid)}"
            )
    if not tables:
        tables = {f"plan sn{sn:g} sp{sp:g}": (sn, sp) for sn, sp in sorted(grid)}
    return tables


def media_intro(media: Sequence[str], seeds: Sequence[int], tol) -> str:
    """The paragraph under the title of a study over media: what was run and what the numbers are."""
    return (
        f"Media {list(media)} (conf/sim/medium/), seeds {list(seeds)} each; every medium has its own demonstrations, "
        "DTW alignment, CV-chosen policies and executions. Errors are total square tracking errors [m^2], mean ± sd "
        "over seeds; "
        f"*task done*: seeds whose execution did not diverge and stayed within {100 * tol.depth_tol:g} % of the "
        "plan's depth and "
        f"{100 * tol.parallel_tol:g} % of its parallel length at every sample (`conf/{CLAIMS_FILE}`)."
    )


def claims_per_medium(long: pd.DataFrame, media: Sequence[str]) -> pd.DataFrame:
    """The verdicts of :func:`judge_claims` (``long``) with one column per medium, in the order of ``media``."""
    wide = long.pivot_table(
        index=["claim", "kind", "metric", "plan", "paper"],
        columns="medium",
        values="held",
        aggfunc="first",
        sort=False,
    )
    wide = wide[[m for m in media if m in wide.columns]].reset_index()
    wide.columns.name = None
    return wide


def claims_page(wide: pd.DataFrame, study_name: str, seeds: Sequence[int], claimset) -> str:
    """``claims.md`` of a study over media: how the claims are judged and the verdicts per medium."""
    tol = claimset.outcome
    return (
        "\n".join(
            [
                f"# Claims of paper 000 per medium ({study_name})",
                "",
                f'Seeds {list(seeds)} per medium; orderings on mean errors, "≈" within '
                f"{100 * claimset.similar.rtol:g} "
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
        + "\n"
    )


def media_claims_lines(wide: pd.DataFrame, long: pd.DataFrame) -> list[str]:
    """The claims section of a study over media: the verdicts per medium, then what was measured."""
    return [
        "",
        "## Claims of the paper, per medium",
        "",
        wide.drop(columns=["metric", "plan"]).to_markdown(index=False),
        "",
        "What we measured (`claims_detail.csv`):",
        "",
        long[["claim", "medium", "ours"]].to_markdown(index=False),
    ]


def table1(mse: pd.DataFrame) -> pd.DataFrame:
    """Table I: the force estimation error on the training demos, mean and sd over seeds (and their number)
    per medium, variant, direction and demo; ``mse`` has one row per seed (column ``mse_N2``)."""
    g = mse.groupby(["medium", "variant", "direction", "demo"], sort=False)["mse_N2"]
    return pd.DataFrame({"mean": g.mean(), "sd": g.std(ddof=1).fillna(0.0), "n_seeds": g.count()}).reset_index()


def table1_lines(t1: pd.DataFrame, media: Sequence[str], paper_table1: Mapping | None = None) -> list[str]:
    """Table I of LR per medium (``[]`` without LR), then the paper's (``{"normal": [...], "parallel": [...]}``)."""
    lr = t1[t1.variant == "method=lr"]
    if not len(lr):
        return []
    lines = ["", "## Table I: LR's mean square force error on the training demos [N^2]", ""]
    tab = pd.DataFrame(
        index=[f"{m}: {d}" for m in media for d in ("normal", "parallel")],
        columns=list(dict.fromkeys(lr.demo)),
        dtype=object,
    )
    for r in lr.itertuples():
        tab.loc[f"{r.medium}: {r.direction}", r.demo] = f"{r.mean:.4g} ± {r.sd:.2g}"
    lines += [tab.rename_axis("medium: direction").to_markdown()]
    if paper_table1:
        ptab = pd.DataFrame(
            [paper_table1["normal"], paper_table1["parallel"]],
            index=["normal", "parallel"],
            columns=[f"Demo{k + 1}" for k in range(len(paper_table1["normal"]))],
        )
        lines += ["", "Paper 000, Table I:", "", ptab.rename_axis("direction").to_markdown(floatfmt=".4g")]
    return lines


def plan_tables_lines(
    tname: str,
    plan: tuple[float, float],
    summary: pd.DataFrame,
    media: Sequence[str],
    labels: Sequence[str],
    paper: Mapping | None = None,
) -> list[str]:
    """One paper table (``tname``, its ``plan``) of a study over media: :func:`plan_table` of each medium
    stacked, then the paper's numbers of it (``paper``: label -> [E_n, E_p]) unless None."""
    sn, sp = plan
    lines = ["", f"## {tname} (scale_n = {sn:g}, scale_p = {sp:g}) [m^2]", ""]
    tabs = []
    for m in media:
        s = summary[(summary.medium == m) & np.isclose(summary.scale_n, sn) & np.isclose(summary.scale_p, sp)]
        t = plan_table(s, labels)
        t.index = [f"{m}: {r}" for r in t.index]
        tabs.append(t)
    lines += [pd.concat(tabs).rename_axis("medium: error").to_markdown()]
    if paper is not None:
        ptab = pd.DataFrame(dict(paper), index=["E_n", "E_p"])
        lines += ["", f"Paper 000, {tname}:", "", ptab.rename_axis("error").to_markdown(floatfmt=".4g")]
    return lines


def media_page(study, intro: str, claim_lines: Sequence[str], table_lines: Sequence[str]) -> str:
    """The page of a study over media: title, :func:`media_intro`, the claims, then the tables."""
    return "\n".join([f"# {study.paper}: {study.name}", "", intro, *claim_lines, *table_lines]) + "\n"


def tables_page(study, intro: str, table_lines: Sequence[str]) -> str:
    """``tables.md`` of a study over media (for the README): its page without the claims."""
    return "\n".join([f"# {study.paper}: {study.name}, tables", "", intro, *table_lines]) + "\n"


def media_figure(summary: pd.DataFrame, tables: Mapping, media: Sequence[str], study_name: str, seeds: Sequence[int]):
    """The tracking errors of each paper table per medium (:func:`lfd.plots.sculpt.plot_media_errors`)."""
    from ..plots.sculpt import plot_media_errors

    return plot_media_errors(
        summary,
        tables,
        media,
        title=f"{study_name}: tracking errors per medium (mean ± sd over seeds {list(seeds)})",
    )


# ------------------------------------------------------------ execution figures
def plan_executions(runs: Mapping[str, tuple[Mapping, Mapping]], plan_index: int):
    """The plan ``plan_index`` of the cells' ``executions.npz`` and each variant's execution of it.

    Parameters
    ----------
    runs : mapping
        label -> (arrays, meta) of one cell's ``executions.npz`` (``t_s``, ``x_ref_m``, ``scales``,
        ``f_pred_N``, ``x_hat_m``; meta ``status`` per plan), in the order to draw them.
    plan_index : int

    Returns
    -------
    (Plan, dict) or None
        The plan and label -> :class:`lfd.experiments.sculpt_generalize.Execution` of the variants
        that did not diverge on it; None when all did.
    """
    from .sculpt_generalize import Execution, Plan

    execs, plan = {}, None
    for label, (arrs, meta) in runs.items():
        if meta["status"][plan_index] != "ok":
            continue
        sn, sp = arrs["scales"][plan_index]
        x_plan = arrs["x_ref_m"] * np.array([sn, sp])
        plan = Plan(
            t=arrs["t_s"], x=x_plan, xd=np.zeros_like(x_plan), xdd=np.zeros_like(x_plan), scale_n=sn, scale_p=sp
        )
        execs[label] = Execution(
            plan=plan, f_pred=arrs["f_pred_N"][plan_index], x_hat=arrs["x_hat_m"][plan_index], E_n=np.nan, E_p=np.nan
        )
    return None if plan is None else (plan, execs)


def execution_figure(plan, execs: Mapping, aligned: Mapping, title: str):
    """Figs. 4-6 look-alike: the executions of one plan (:func:`plan_executions`) over the aligned
    demos' forces (``aligned``: ``t_s``, ``f_N``)."""
    from ..plots.sculpt import plot_generalization

    return plot_generalization(plan, execs, demo_forces=aligned["f_N"], demo_t=aligned["t_s"], title=title)
