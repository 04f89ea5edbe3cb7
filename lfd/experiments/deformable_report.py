"""The study report of a deformable-object study (paper 001): tables, claims and figures from its cells.

:func:`study_report` reads every cell's ``results.csv`` (``python -m lfd execute``), the first
seed's warped demos and plan and the teachers' demos, and returns what the ``aggregate`` stage
(:mod:`lfd.stages.deformable_report`) writes: the table of every stage-cell, the summary (mean ±
sd over seeds per scene and method variant), the claims of the paper judged on the per-seed values
with the claims file's tolerance (:func:`lfd.claims.judge_seed_ordering`), the figures and the
study's markdown page. Where the files
are is the stage's business: it hands over a :class:`StudyFiles` built from the config's path
templates (:mod:`lfd.paths`).
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import pandas as pd

from ..claims import SimilarTolerance, judge_seed_ordering
from ..data import load_arrays
from ..paths import parse_scene, parse_variant, scene_label
from .deformable import METHOD_LABELS, PRIMARY_METRICS

log = logging.getLogger(__name__)

__all__ = ["StudyFiles", "StudyReport", "study_report", "UNDEFINED"]


@dataclass(frozen=True)
class StudyFiles:
    """Where a study's inputs lie (the stage builds it from ``cfg.paths``).

    Attributes
    ----------
    study_dir : Path
    cell : callable ``(scene, variant, seed) -> Path``
        Directory of one cell.
    warped : callable ``(scene, seed) -> Path``
        Directory of the demos warped into one test scene.
    demos : callable ``seed -> Path``
        Directory of the teachers' demos of one seed (one sub-directory per stage).
    method_params : callable ``method -> mapping``, optional
        The default ``params`` of a method (``conf/method/<name>.yaml``), shown in the labels of
        a sweep's unswept variant.
    """

    study_dir: Path
    cell: Callable[[str, str, int], Path]
    warped: Callable[[str, int], Path]
    demos: Callable[[int], Path]
    method_params: Callable[[str], Mapping] | None = None


@dataclass
class StudyReport:
    """What the aggregate of a study writes (see :func:`study_report`)."""

    all_cells: pd.DataFrame
    summary: pd.DataFrame
    #: primary metrics of the study: (stage, key, title, scale, unit, lower is better)
    metrics: list
    claims: pd.DataFrame | None
    #: file name (``sweep.png``, ``warped_demos.png``, ``gains.png``) -> matplotlib figure, in order
    figures: dict[str, Any] = field(default_factory=dict)
    markdown: str = ""


def _stages(task: str) -> tuple[str, ...]:
    from lfd.tasks import get_task

    return get_task(task).stages


def _fmt(m: float, sd: float, scale: float, n_ok: int, n: int, n_undef: int = 0, undef: str = "undefined") -> str:
    """``mean ± sd`` of the finished cells; diverged cells and cells whose metric is undefined counted."""
    if n_ok == 0:
        return f"failed {n}/{n}"
    if n_ok == n_undef:
        s = f"{undef} {n_undef}/{n}"
    else:
        s = f"{m * scale:.3g} ± {(0.0 if not np.isfinite(sd) else sd) * scale:.2g}"
        if n_undef:
            s += f" ({n_undef}/{n} {undef})"
    if n_ok < n:
        s += f" ({n - n_ok}/{n} failed)"
    return s


def _metric_stats(vals: pd.Series, cells: list[str], metric: str) -> tuple[float, float, int]:
    """Mean, sd and the number of infinite values of one metric over the finished cells.

    An infinite value is a defined outcome (a knot that came undone has no loop: ``inf``) and is
    counted, not averaged. NaN is never a result of a finished cell: it is refused, naming the cells.
    """
    v = vals.to_numpy(float)
    if np.isnan(v).any():
        bad = [c for c, x in zip(cells, v) if np.isnan(x)]
        raise ValueError(
            f"{metric} is NaN in finished cell(s) {bad}: their results.csv is damaged or the metric "
            "failed; delete those cell directories and rerun `snakemake`"
        )
    finite = v[np.isfinite(v)]
    return (
        float(finite.mean()) if finite.size else np.nan,
        float(finite.std(ddof=1)) if finite.size > 1 else 0.0,
        int(v.size - finite.size),
    )


#: How a cell whose metric is not finite (but whose simulation finished) reads in a table.
UNDEFINED = {"loop_diameter_m": "knot lost"}


def study_report(
    study, files: StudyFiles, partial: bool = False, claims: list[dict] = (), similar: SimilarTolerance | None = None
) -> StudyReport:
    """Study table (mean ± sd over seeds), paper numbers, claims, figures of a deformable study.

    Parameters
    ----------
    study : lfd.config.StudyConfig
        The study (``task``, ``scenes``, ``variants``, ``seeds``, ``stages``, ``params.paper``, ...).
    files : StudyFiles
    partial : bool
        Summarise the cells that exist so far (``aggregate_partial``); the page says which are missing.
    claims : list of dict
        The paper's claims the study checks (``conf/claims/<study>.yaml``).
    similar : SimilarTolerance, optional
        The claims file's tolerance (its ``similar:`` block; :func:`lfd.claims.load_deformable_claims`):
        an ordering holds where the means differ by more than ``z`` standard errors of the
        difference. Default: :class:`lfd.claims.SimilarTolerance`'s.

    Raises
    ------
    FileNotFoundError
        A cell has not run (unless ``partial``), or none has.
    ValueError
        A finished cell holds a NaN metric.
    """
    task = study.task
    swept = _swept_keys(study.variants)

    def label(v: str, short: bool = False) -> str:
        return _variant_label(v, short=short, swept=swept, method_params=files.method_params)

    df, missing, n_read = _read_cells(study, files, partial)
    metrics = [m for m in PRIMARY_METRICS[task] if m[0] in (study.stages or _stages(task))]
    summary = _summary(df, metrics, files)
    lines = _intro_lines(study, missing, n_read)
    lines += _metric_lines(study, summary, metrics, label)
    lines += _slip_lines(df, list(study.variants), len(study.seeds), label)
    lines += _paper_lines(study)
    lines += _initial_lines(df, metrics, list(study.variants), label)
    lines += _teacher_lines(study, files, metrics)
    if study.name in ("rope_tighten", "rope_gain_prior"):  # Fig. 5: do the learned gains drop where force matters?
        from .gain_chain import gains_table_lines

        lines += gains_table_lines(study, files)
    lines += _span_lines(study, files)
    # claims: judged on the per-seed values of the finished cells, with the claims file's tolerance
    claims_tab = _claims_table(df, claims, similar or SimilarTolerance(), PRIMARY_METRICS[task])
    if claims_tab is not None:
        lines += ["", "## Claims of the paper", "", claims_tab.to_markdown(index=False)]
    figures = _figures(study, files, summary, metrics, label)
    lines += ["", "Figures: " + ", ".join(f"[{f}]({f})" for f in figures)]
    lines += _before_after_lines(study, files)
    return StudyReport(
        all_cells=df,
        summary=summary,
        metrics=metrics,
        claims=claims_tab,
        figures=figures,
        markdown="\n".join(lines) + "\n",
    )


def _read_cells(study, files: StudyFiles, partial: bool) -> tuple[pd.DataFrame, list[str], int]:
    """Every cell's ``results.csv`` in one table (columns ``scene``, ``variant``, ``seed`` added); the
    names of the cells that have not run (``partial`` only, else they raise) and the number read."""
    frames = []
    missing = []
    for sc in study.scenes:
        for v in study.variants:
            for s in study.seeds:
                p = files.cell(sc, v, s) / "results.csv"
                if not p.exists() and partial:
                    missing.append(p.parent.name)
                    continue
                if not p.exists():
                    raise FileNotFoundError(
                        f"{p} is missing: run `python -m lfd execute study={study.name} "
                        f"task={study.task} {' '.join(parse_variant(v))} scene='{sc}' "
                        f"seed={s}` first"
                    )
                frames.append(pd.read_csv(p).assign(scene=scene_label(parse_scene(sc)), variant=v, seed=s))
    if not frames:
        raise FileNotFoundError(f"no cell of study {study.name} has finished yet (looked in {files.study_dir})")
    return pd.concat(frames, ignore_index=True), missing, len(frames)


def _summary(df: pd.DataFrame, metrics, files: StudyFiles) -> pd.DataFrame:
    """Per scene and variant: the number of seeds, and per metric its mean, sd and number of
    undefined values over the finished cells (:func:`_metric_stats`) and the finished cells' number."""
    rows = []
    for (sc, v), g in df.groupby(["scene", "variant"], sort=False):
        row = {"scene": sc, "variant": v, "n_seeds": int(g.seed.nunique())}
        for stage, key, *_ in metrics:
            gs = g[g.stage == stage]
            ok = gs[gs.status == "ok"]
            vals = ok[key].astype(float) if key in ok else pd.Series(dtype=float)
            mean, sd, n_undef = _metric_stats(vals, [files.cell(sc, v, s).name for s in ok.seed], f"{stage}.{key}")
            row[f"{stage}.{key}.mean"], row[f"{stage}.{key}.sd"] = mean, sd
            row[f"{stage}.{key}.n_undefined"] = n_undef
            row[f"{stage}.n_ok"] = int(len(ok))
        rows.append(row)
    return pd.DataFrame(rows)


def _intro_lines(study, missing: list[str], n_read: int) -> list[str]:
    """The page's title and first paragraph; which cells are missing from a partial aggregate."""
    lines = [
        f"# {study.paper}: {study.name}",
        "",
        f"Task `{study.task}`, test scenes {list(study.scenes)}, demos at the default size; mean ± sd over seeds "
        f"{list(study.seeds)} (scene and demo seeds). Every cell ends in a physical outcome: an object "
        "that slipped out of a gripper (past the grip limit) or an arm that stalled at its force limit is "
        "counted in the table 'Slips and stalls'; a simulation that diverges is a bug in the world and stops "
        "the study instead of entering a table.",
    ]
    if missing:
        lines += [
            "",
            f"**Incomplete: {len(missing)} of {len(missing) + n_read} cells have not run yet** "
            f"(aggregated with `aggregate_partial=true`; the n of each entry is in `summary.csv`). "
            f"Missing: {', '.join(missing[:12])}{' …' if len(missing) > 12 else ''}.",
        ]
    return lines


def _metric_lines(study, summary: pd.DataFrame, metrics, label: Callable[[str], str]) -> list[str]:
    """One table per primary metric: mean ± sd per scene (rows) and variant (columns)."""
    lines = []
    for stage, key, title, scale, unit, lower in metrics:
        tab = summary.pivot(index="scene", columns="variant", values=f"{stage}.{key}.mean")
        cells = pd.DataFrame("not run", index=tab.index, columns=tab.columns, dtype=object)
        for r in summary.itertuples(index=False):
            rd = dict(zip(summary.columns, r))
            txt = _fmt(
                rd[f"{stage}.{key}.mean"],
                rd[f"{stage}.{key}.sd"],
                scale,
                rd[f"{stage}.n_ok"],
                rd["n_seeds"],
                rd[f"{stage}.{key}.n_undefined"],
                UNDEFINED.get(key, "undefined"),
            )
            if rd["n_seeds"] < len(study.seeds):
                txt += f" [n={rd['n_seeds']}]"
            cells.loc[rd["scene"], rd["variant"]] = txt
        cells = cells[[v for v in study.variants if v in cells.columns]]
        cells.columns = [label(v) for v in cells.columns]
        better = {True: " (lower is better)", False: " (higher is better)", None: ""}[lower]
        lines += ["", f"## {title} [{unit}]{better}", "", cells.rename_axis("scene").to_markdown()]
    return lines


def _paper_lines(study) -> list[str]:
    """The paper's numbers of the study (``study.params.paper``), if it has them."""
    paper = (study.params or {}).get("paper")
    if not paper:
        return []
    unit = paper.get("unit", "")
    pscenes = [str(x) for x in paper.get("scenes", study.scenes)]
    ptab = pd.DataFrame(
        {METHOD_LABELS.get(k, k): v for k, v in paper.items() if k not in ("unit", "note", "scenes")}, index=pscenes
    )
    lines = ["", f"## Paper [{unit}]", "", ptab.rename_axis("scene").to_markdown()]
    if paper.get("note"):
        lines += ["", str(paper["note"])]
    return lines


def _figures(study, files: StudyFiles, summary: pd.DataFrame, metrics, label: Callable[..., str]) -> dict[str, Any]:
    """The study's figures, in order: the sweep of its first metric (several scenes, or a parameter
    sweep), the first seed's demos warped into the last scene, and the learned gains of ``ours``."""
    from ..plots.deformable import plot_gains, plot_metric_sweep, plot_variant_sweep, plot_warped

    task = study.task
    figures = {}
    s0 = study.seeds[0]
    if len(metrics) and (len(study.scenes) > 1 or study.table == "sweep"):
        stage, key, title, scale, unit, lower = metrics[0]
        if len(study.scenes) > 1:
            fig = plot_metric_sweep(
                summary,
                f"{stage}.{key}",
                title=f"{study.name}: {title} (mean ± sd over seeds)",
                scale=scale,
                unit=unit,
                variant_order=list(study.variants),
            )
        else:  # one scene, the method's parameters swept
            fig = plot_variant_sweep(
                summary,
                f"{stage}.{key}",
                {v: label(v, short=True) for v in study.variants},
                title=f"{study.name} ({summary.scene.iloc[0]}): {title}, mean ± sd over seeds",
                scale=scale,
                unit=unit,
            )
        figures["sweep.png"] = fig
    sc0 = scene_label(parse_scene(study.scenes[-1]))
    first_stage = (study.stages or _stages(task))[0]
    wfile = files.warped(sc0, s0) / f"{first_stage}.npz"
    if wfile.exists():
        a, _ = load_arrays(wfile)
        figures["warped_demos.png"] = plot_warped(
            a, title=f"{task} ({sc0}, seed {s0}): demos warped into the test scene"
        )
    ours_v = [v for v in study.variants if v.startswith("method=ours")]
    if ours_v:
        pfile = files.cell(sc0, ours_v[0], s0) / "plan.npz"
        if pfile.exists():
            a, _ = load_arrays(pfile)
            figures["gains.png"] = plot_gains(a, first_stage, title=f"{task} ({sc0}, seed {s0}): learned Kp over time")
    return figures


def _before_after_lines(study, files: StudyFiles) -> list[str]:
    """Links to the before/after renders the first seed's cells wrote, in the scene where most exist
    (the last scene first; a diverged cell has none)."""
    s0 = study.seeds[0]
    sc0 = scene_label(parse_scene(study.scenes[-1]))
    best = []
    for sc in [sc0] + [scene_label(parse_scene(x)) for x in study.scenes]:
        ba = [
            files.cell(sc, v, s0) / f"{st}_before_after.png"
            for v in study.variants
            for st in (study.stages or _stages(study.task))
        ]
        ba = [f for f in ba if f.exists()]
        if len(ba) > len(best[1] if best else []):
            best = [sc, ba]
    if not best:
        return []
    sc_ba, ba = best
    return [
        "",
        "Before/after renders (seed "
        + str(s0)
        + ", "
        + sc_ba
        + "): "
        + ", ".join(
            f"[{f.parent.name.split(',seed=')[0].split(',', sc_ba.count(',') + 1)[-1]} {f.stem.split('_')[0]}]"
            f"({f.relative_to(files.study_dir)})"
            for f in ba
        ),
    ]


def _claims_table(df: pd.DataFrame, claims, tol: SimilarTolerance, metrics) -> pd.DataFrame | None:
    """The paper's ordering claims judged on the per-seed values of ``df`` (one row per claim whose scene ran).

    ``df`` has one row per stage-cell (``scene``, ``variant``, ``seed``, ``stage``, ``status`` and
    the metrics). A finished cell whose metric is undefined (``inf``, e.g. a lost knot) counts as the
    metric's worst outcome (``metrics``' direction); a cell that did not finish leaves its method not
    judged (:func:`lfd.claims.judge_seed_ordering`).
    """
    lower = {(m[0], m[1]): m[5] for m in metrics}
    claims_rows = []
    for cl in claims:
        sc = scene_label(parse_scene(cl.get("scene", "")))
        sub = df[df.scene == sc]
        if sub.empty:
            continue  # scene not run on this budget
        stage, key = cl["stage"], cl["metric"]
        values, n_failed, variant_of = {}, {}, {}
        for v, g in sub.groupby("variant", sort=False):
            m = parse_variant(v)[0].split("=", 1)[1]
            if m in variant_of:
                raise ValueError(
                    f"claim {cl['text']!r}: variants {variant_of[m]!r} and {v!r} are both method {m!r}; "
                    "a claims file names one variant per method"
                )
            variant_of[m] = v
            gs = g[g.stage == stage]
            ok = gs[gs.status == "ok"]
            vals = ok[key].to_numpy(float) if key in ok else np.zeros(0)
            if lower.get((stage, key)) is False:
                vals = np.where(np.isposinf(vals), -np.inf, vals)  # undefined: the worst, for a higher-is-better metric
            values[m], n_failed[m] = vals, int(len(gs) - len(ok))
        j = judge_seed_ordering(
            cl["relation"], values, tol, n_failed=n_failed, undefined=UNDEFINED.get(key, "undefined")
        )
        claims_rows.append(
            {
                "claim": cl["text"],
                "scene": sc,
                "metric": f"{stage}.{key}",
                "paper": cl["relation"],
                "ours": j.ours,
                "held": j.verdict,
            }
        )
    return pd.DataFrame(claims_rows) if claims_rows else None


def _slip_lines(df: pd.DataFrame, variants: list[str], n_seeds: int, label: Callable[[str], str]) -> list[str]:
    """Table of the robot outcomes: cells in which an object slipped (largest force), a gripper missed
    its grasp (closed with nothing between its pads), and stall time."""
    if "slipped" not in df:
        return []
    cells = {}
    for (sc, v), g in df.groupby(["scene", "variant"], sort=False):
        per_seed = g.groupby("seed").agg(
            slipped=("slipped", "max"), force=("slip_force_N", "max"), stall=("stall_fraction", "max")
        )
        n_slip = int((per_seed.slipped > 0).sum())
        txt = f"slipped {n_slip}/{len(per_seed)}"
        if n_slip:
            txt += f" (at ≤ {per_seed.force[per_seed.slipped > 0].max():.0f} N)"
        if "missed_grasp" in g and (g.missed_grasp > 0).any():  # closed on nothing: not a slip
            txt += f", missed grasp {int((g.groupby('seed').missed_grasp.max() > 0).sum())}/{len(per_seed)}"
        st = float(per_seed.stall.max())
        txt += f", stalled {100 * st:.0f} % of steps" if st > 0 else ", no stall"
        if "unreachable" in g and (g.unreachable > 0).any():  # a plan the arms cannot reach, refused
            n_ref = int((g.groupby("seed").unreachable.max() > 0).sum())
            txt += f", plan refused (out of reach) {n_ref}/{len(per_seed)}"
        cells.setdefault(sc, {})[label(v)] = txt
    tab = pd.DataFrame(cells).T
    cols = [label(v) for v in variants]
    tab = tab[[c for c in cols if c in tab.columns]]
    n_slip = int((df.slipped > 0).sum())
    n_div = int((df.status != "ok").sum()) if "status" in df else 0
    n_ref = int((df.unreachable > 0).sum()) if "unreachable" in df else 0
    n_miss = int((df.missed_grasp > 0).sum()) if "missed_grasp" in df else 0
    total = (
        f"In all: {len(df)} stage-cells of {df.groupby(['scene', 'variant', 'seed']).ngroups} cells, "
        f"{n_div} diverged, {n_slip} in which an object slipped out of a gripper"
        + (f", {n_miss} in which a gripper missed its grasp (closed with nothing between its pads)" if n_miss else "")
        + (f", {n_ref} whose plan the arms could not reach (refused, the arms held their pose)." if n_ref else ".")
    )
    return [
        "",
        "## Slips and stalls (cells of each method; largest stall time of an arm)",
        "",
        tab.rename_axis("scene").to_markdown(),
        "",
        total,
    ]


def _initial_lines(df: pd.DataFrame, metrics, variants: list[str], label: Callable[[str], str]) -> list[str]:
    """The test scenes before the plan: mean ± sd of ``initial_<metric>`` over the cells that finished.

    Read next to the table, it says whether a method improved the scene or made it worse.
    """

    lines = []
    for stage, key, title, scale, unit, _lower in metrics:
        col = f"initial_{key}"
        ok = df[(df.stage == stage) & (df.status == "ok")] if "status" in df else df.iloc[:0]
        if col not in ok or ok[col].isna().all():
            continue
        tab = (
            ok.groupby(["scene", "variant"], sort=False)[col]
            .agg(lambda v: f"{v.mean() * scale:.3g} ± {(v.std() if len(v) > 1 else 0.0) * scale:.2g} (n={len(v)})")
            .unstack()
        )
        tab = tab[[v for v in variants if v in tab.columns]]
        tab.columns = [label(v) for v in tab.columns]
        lines += [
            "",
            f"## Before the plan: {title} [{unit}] of the test scenes (cells that finished)",
            "",
            tab.fillna("-").rename_axis("scene").to_markdown(),
        ]
    return lines


#: force readings shown beside a study's headline metrics in the demos' table: (key, title, unit)
_DEMO_FORCES = (("tension_N", "rope tension", "N"), ("mean_normal_force_N", "eraser's normal force", "N"))


def _teacher_lines(study, files: "StudyFiles", metrics) -> list[str]:
    """The headline metrics of the demonstrations (demo size, all seeds), for both passes of each.

    A demo is recorded as paper 001's Sec. VII records a kinesthetic one: the teacher's pass, then
    a stiff joint replay in the rebuilt scene whose poses and forces are the demo. The table gives
    the world's metrics at the end of each: ``teacher_metrics_after`` (what the teacher reached) and
    ``metrics_after_replay`` (what the recorded demo did; ``metrics_after`` for a demo without a
    replay), so a table can be read against what the demonstrations themselves achieved, and the
    force the replay reproduced (rope tension, the eraser's normal force) against the teacher's.
    """
    rows = []
    have = {(m[0], m[1]) for m in metrics}  # a force already among the headline metrics is listed once
    extra = [
        (st, key, title, 1.0, unit, True)
        for key, title, unit in _DEMO_FORCES
        for st in dict.fromkeys(m[0] for m in metrics)
        if (st, key) not in have
    ]
    for stage, key, title, scale, unit, _lower in list(metrics) + extra:
        vals = {"teacher": [], "replay": []}
        for s in study.seeds:
            for f in sorted((files.demos(s) / stage).glob("demo_*.npz")):
                _, meta = load_arrays(f)
                meta = meta or {}
                replay = meta.get("metrics_after_replay") or meta.get("metrics_after") or {}
                for which, src in (("teacher", meta.get("teacher_metrics_after") or {}), ("replay", replay)):
                    v = src.get(key)
                    if v is not None and np.isfinite(float(v)):
                        vals[which].append(float(v))
        if not vals["replay"]:
            continue
        row = {"metric": f"{title} [{unit}]"}
        for which, col in (("teacher", "teacher's pass"), ("replay", "stiff replay (the demo)")):
            v = vals[which]
            row[col] = (
                f"{np.mean(v) * scale:.3g} ± {(np.std(v, ddof=1) if len(v) > 1 else 0.0) * scale:.2g}" if v else "-"
            )
        v = vals["replay"]
        row["range (demo)"] = f"{min(v) * scale:.3g} – {max(v) * scale:.3g}"
        row["n demos"] = len(v)
        rows.append(row)
    if not rows:
        return []
    return [
        "",
        "## The teachers' own demos (demo size, mean ± sd): the teacher's pass and its stiff replay",
        "",
        pd.DataFrame(rows).to_markdown(index=False),
    ]


def _pm(vals) -> str:
    return f"{np.mean(vals):.3g} ± {np.std(vals, ddof=1) if len(vals) > 1 else 0.0:.2g}"


def _extent_m(cloud: np.ndarray) -> float:
    """Extent [m] of a cloud (N, 3) along its principal axis in the table plane (x, y)."""
    xy = cloud[:, :2] - cloud[:, :2].mean(axis=0)
    axis = np.linalg.svd(xy, full_matrices=False)[2][0]
    return float(np.ptp(xy @ axis))


def _max_span_m(pos: np.ndarray) -> float:
    """Largest distance between the two grippers over a trajectory ``pos`` of shape (T, 2, 3) [m]."""
    return float(np.max(np.linalg.norm(pos[:, 0] - pos[:, 1], axis=-1)))


def _span_lines(study, files: "StudyFiles") -> list[str]:
    """Diagnostic for knot tightening: how far apart the commanded grippers go, per rope length.

    The ratio max_t |p_1(t) - p_2(t)| / L of the executed plan (the warped mean trajectory, the
    same for every method of a cell's scene and seed) against the same ratio of the reference
    demos. A ratio near or above 1 commands the ends further apart than the rope allows, so a
    stiff controller must stretch the chain. Read from each cell's ``plan.npz``.
    """
    if study.task != "rope":  # only in knot tightening do the two grippers pull the rope's ends apart
        return []
    rows = []
    for sc in study.scenes:
        scene = parse_scene(sc)
        if "length_m" not in scene:
            return []
        label = scene_label(scene)
        ratios = []
        for s in study.seeds:
            for v in study.variants:
                pfile = files.cell(label, v, s) / "plan.npz"
                if pfile.exists():
                    a, _ = load_arrays(pfile)
                    pos = [a[k] for k in a if k.endswith(".pos_m") and a[k].ndim == 3 and a[k].shape[1] == 2]
                    if pos:
                        ratios.append(max(_max_span_m(x) for x in pos) / float(scene["length_m"]))
                    break  # one plan per scene and seed: the mean trajectory is shared by the methods
        spread = []
        for s in study.seeds:
            wfile = files.warped(sc, s) / f"{(study.stages or _stages(study.task))[0]}.npz"
            if wfile.exists():
                a, _ = load_arrays(wfile)
                demo = [_extent_m(a[k]) for k in a if re.fullmatch(r"demo_cloud_\d+", k)]
                if demo and "test_cloud_m" in a:
                    spread.append(_extent_m(a["test_cloud_m"]) / float(np.mean(demo)))
        if ratios:
            rows.append(
                {
                    "scene": label,
                    "rope length [m]": float(scene["length_m"]),
                    "max gripper span / length (plan)": _pm(ratios),
                    "test / demo cloud extent": _pm(spread) if spread else "-",
                    "n seeds": len(ratios),
                }
            )
    demo_ratios = []
    for s in study.seeds:
        ddir = files.demos(s)
        for f in sorted(ddir.glob("*/demo_*.npz")):
            a, meta = load_arrays(f)
            L = (meta or {}).get("params", {}).get("length_m") if isinstance(meta, dict) else None
            if "pos_m" in a and a["pos_m"].ndim == 3 and a["pos_m"].shape[1] == 2 and L:
                demo_ratios.append(_max_span_m(a["pos_m"]) / float(L))
    if not rows:
        return []
    out = [
        "",
        "## Diagnostic: commanded gripper span",
        "",
        "Largest distance between the two grippers along the executed plan (the warped mean trajectory, "
        "shared by the three methods) divided by the test rope's length, mean ± sd over seeds; and the "
        "extent of the test scene's cloud along its principal axis over the mean extent of the demo clouds "
        "(a rough measure of how much TPS-RPM stretches the demonstrated motion; the demo rope is 1.3 m).",
    ]
    if demo_ratios:
        out += [
            f"The teachers' demos reach {np.mean(demo_ratios):.3g} ± {np.std(demo_ratios, ddof=1):.2g} "
            f"(n = {len(demo_ratios)} demos)."
        ]
    out += ["", pd.DataFrame(rows).to_markdown(index=False)]
    return out


def _variant_label(
    v: str, short: bool = False, swept: tuple = (), method_params: Callable[[str], Mapping] | None = None
) -> str:
    """A table label for a study variant: ``"method=ours,sigma=0.1"`` -> ``"ours (learned gains + force) (sigma=0.1)"``.

    ``short`` drops the method's long name (``"ours (sigma=0.1)"``), for figure axes. ``swept``
    names parameters other variants of the study override: a variant that leaves them at the
    method's defaults (``method_params(method)``, the ``params`` of ``conf/method/<name>.yaml``)
    shows those values, marked "default".
    """
    method = parse_variant(v)[0].split("=", 1)[1]
    name = method if short else METHOD_LABELS.get(method, method)
    extra = dict(e.split("=", 1) for e in parse_variant(v)[1:])
    extra = {k.split(".")[-1]: val for k, val in extra.items()}
    missing = [k for k in swept if k not in extra]
    if missing and method_params is not None:
        params = method_params(method)
        shown = ", ".join(f"{k}={params[k]}" for k in missing if k in params)
        if shown:
            return name + f" ({', '.join([*(f'{k}={val}' for k, val in extra.items()), shown])}; default)"
    return name + (" (" + ", ".join(f"{k}={val}" for k, val in extra.items()) + ")" if extra else "")


def _swept_keys(variants) -> tuple:
    """Method parameters that some variant of the study overrides, in first-seen order."""
    keys = [e.split("=", 1)[0].split(".")[-1] for v in variants for e in parse_variant(v)[1:]]
    return tuple(dict.fromkeys(keys))
