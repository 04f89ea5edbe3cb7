"""Do two runs of the reproduction agree? Every study's table, cell by cell, within the seeds' spread.

For each study table that both result directories hold (``<study>/summary.csv``, and
``sculpt_table1/table1.csv``), rows are paired on their non-numeric columns and scale factors
(scene, variant, medium, scale_n, scale_p, ...). Every metric with a mean and a spread over seeds
(``<m>.mean`` / ``<m>.sd`` in the deformable tables, ``<m>_mean`` / ``<m>_sd`` in the sculpting
ones) is compared as

    ratio = |mean_new - mean_ref| / max(sd_ref, sd_new)

(the difference in units of one seed's standard deviation); a cell agrees when ratio <= 1
(``--tol``). A metric without a spread (medians, counts, Table I's errors) must agree to 1e-9
relative (``identical``) or is listed as differing, without entering the verdict. The script prints
per study the number of compared cells, how many are identical, the worst cell with its ratio,
and the verdict; exit status 1 when any cell is outside the spread, a study or row is missing, or
no study could be compared.

    python workflow/scripts/compare_runs.py --reference /path/to/last/results --results results

``--cells`` compares cell by cell instead: every cell directory that both result directories hold
(``<study>/<cell>/metrics.json``) must report the same metrics, exactly (timings aside: keys ending
in ``wall_s``, ``cpu_s`` or ``steps_per_s``). That is the check of a change that must change no
number (a refactor, sharing identical cells), and it works on part of a study (e.g. two of its
seeds, ``study.seeds=[0,1]``) where the tables over seeds cannot be compared.

    python workflow/scripts/compare_runs.py --cells --reference /path/to/ref/results --results results
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

KEY_NUMERIC = {"scale_n", "scale_p", "depth_scale", "length_scale"}


def tables(results: Path) -> dict[str, Path]:
    """``{study: table file}`` of a results directory."""
    out = {p.parent.name: p for p in sorted(Path(results).glob("*/summary.csv"))}
    t1 = Path(results) / "sculpt_table1" / "table1.csv"
    if t1.exists():
        out["sculpt_table1"] = t1
    return out


def _keys(df: pd.DataFrame) -> list[str]:
    return [c for c in df.columns if not pd.api.types.is_numeric_dtype(df[c]) or c in KEY_NUMERIC]


def _pairs(cols) -> list[tuple[str, str, str]]:
    """(metric, mean column, sd column) of every metric with a spread."""
    out = []
    for c in cols:
        for mean_sfx, sd_sfx in ((".mean", ".sd"), ("_mean", "_sd")):
            if c.endswith(mean_sfx) and c[: -len(mean_sfx)] + sd_sfx in cols:
                out.append((c[: -len(mean_sfx)], c, c[: -len(mean_sfx)] + sd_sfx))
    return out


def compare_table(ref: pd.DataFrame, new: pd.DataFrame, tol: float = 1.0) -> dict:
    """Compare one study's table of two runs (see the module docstring)."""
    keys = _keys(ref)
    if keys != _keys(new):
        return {"error": f"key columns differ: {keys} vs {_keys(new)}"}
    r = ref.set_index(keys) if keys else ref
    n = new.set_index(keys) if keys else new
    missing = [str(i) for i in r.index if i not in n.index]
    extra = [str(i) for i in n.index if i not in r.index]
    common = [i for i in r.index if i in n.index]
    pairs = _pairs(list(r.columns))
    spread_cols = {c for _, m, s in pairs for c in (m, s)}
    cells, identical, worst, outside = 0, 0, None, []
    for idx in common:
        a, b = r.loc[idx], n.loc[idx]
        for metric, mc, sc in pairs:
            ma, mb = float(a[mc]), float(b[mc])
            if math.isnan(ma) and math.isnan(mb):
                continue
            cells += 1
            if ma == mb or abs(ma - mb) <= 1e-9 * max(abs(ma), abs(mb)):
                identical += 1
                ratio = 0.0
            else:
                sd = max(float(a[sc]) if not math.isnan(a[sc]) else 0.0, float(b[sc]) if not math.isnan(b[sc]) else 0.0)
                ratio = abs(ma - mb) / sd if sd > 0 else math.inf
            if worst is None or ratio > worst["ratio"]:
                worst = {
                    "row": idx,
                    "metric": metric,
                    "ref": ma,
                    "new": mb,
                    "ratio": ratio,
                    "sd_ref": float(a[sc]),
                    "sd_new": float(b[sc]),
                }
            if ratio > tol:
                outside.append((idx, metric, ma, mb, ratio))
    other = [c for c in r.columns if c not in spread_cols and pd.api.types.is_numeric_dtype(r[c]) and c in n.columns]
    differing = []
    for c in other:
        x = r.loc[common, c].to_numpy(float)
        y = n.loc[common, c].to_numpy(float)
        both_nan = np.isnan(x) & np.isnan(y)
        d = np.abs(x - y)
        bad = ~both_nan & ~(d <= 1e-9 * np.maximum(np.abs(x), np.abs(y)))
        if bad.any():
            differing.append((c, int(bad.sum()), float(np.nanmax(np.where(bad, d, np.nan)))))
    return {
        "cells": cells,
        "identical": identical,
        "worst": worst,
        "outside": outside,
        "missing": missing,
        "extra": extra,
        "differing_without_spread": differing,
    }


_TIMING = ("wall_s", "cpu_s", "steps_per_s")


def cell_metrics(results: Path) -> dict[tuple[str, str], dict[str, float]]:
    """``{(study, cell): metrics}`` of every cell directory with a ``metrics.json`` (timings left out)."""
    import json

    out = {}
    for f in sorted(Path(results).glob("*/*/metrics.json")):
        m = json.loads(f.read_text())
        m = m.get("metrics", m)
        out[(f.parent.parent.name, f.parent.name)] = {
            k: v for k, v in m.items() if isinstance(v, (int, float)) and not k.endswith(_TIMING)
        }
    return out


def compare_cells(ref: Path, new: Path) -> int:
    """Print, per study, the cells both runs hold and how many report identical metrics; 1 if any differs."""
    a, b = cell_metrics(ref), cell_metrics(new)
    common = sorted(set(a) & set(b))
    print(f"# cells of {new} against {ref}: metrics equal exactly (timings aside)\n")
    print("| study | cells in both | identical | first difference |")
    print("|---|---:|---:|---|")
    bad = 0
    for study in sorted({s for s, _ in common}):
        cells = [c for c in common if c[0] == study]
        first = ""
        same = 0
        for c in cells:
            ma, mb = a[c], b[c]
            keys = sorted(set(ma) | set(mb))
            diff = [
                k for k in keys if not (k in ma and k in mb and (ma[k] == mb[k] or (ma[k] != ma[k] and mb[k] != mb[k])))
            ]
            if diff:
                bad += 1
                k = diff[0]
                first = first or f"{c[1]}: {k} {ma.get(k)} -> {mb.get(k)} ({len(diff)} keys)"
            else:
                same += 1
        print(f"| {study} | {len(cells)} | {same} | {first} |")
    only = len(set(a) ^ set(b))
    print(f"\n{len(common)} cells compared, {len(common) - bad} identical; {only} cells in only one of the two")
    return 1 if bad or not common else 0


def _fmt_row(idx) -> str:
    return ", ".join(str(x) for x in idx) if isinstance(idx, tuple) else str(idx)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", type=Path, required=True, help="results/ of the last full run")
    ap.add_argument("--results", type=Path, default=Path("results"), help="results/ of this run")
    ap.add_argument("--tol", type=float, default=1.0, help="allowed |difference of means| in seed sds (default 1)")
    ap.add_argument("--cells", action="store_true", help="compare the cells both runs hold, exactly")
    a = ap.parse_args(argv)
    if a.cells:
        return compare_cells(a.reference, a.results)
    ref, new = tables(a.reference), tables(a.results)
    if not ref:
        print(f"compare_runs: error: no study tables (*/summary.csv) under {a.reference}", file=sys.stderr)
        return 1
    ok, worst_all, compared = True, None, 0
    print(f"# {a.results} against {a.reference} (a cell agrees when |mean difference| <= {a.tol:g} x the seeds' sd)\n")
    print("| study | cells | identical | worst cell | ref | new | seed sd | ratio | verdict |")
    print("|---|---:|---:|---|---:|---:|---:|---:|---|")
    for study in sorted(ref):
        if study not in new:
            print(f"| {study} | - | - | table missing in {a.results} | | | | | MISSING |")
            ok = False
            continue
        res = compare_table(pd.read_csv(ref[study]), pd.read_csv(new[study]), a.tol)
        if "error" in res:
            print(f"| {study} | - | - | {res['error']} | | | | | ERROR |")
            ok = False
            continue
        compared += 1
        w = res["worst"]
        verdict = "agrees" if not res["outside"] and not res["missing"] else "DIFFERS"
        ok &= verdict == "agrees"
        if w is None:
            print(f"| {study} | 0 | 0 | (no metric with a spread) | | | | | {verdict} |")
        else:
            sd = max(w["sd_ref"], w["sd_new"])
            print(
                f"| {study} | {res['cells']} | {res['identical']} | {_fmt_row(w['row'])}: {w['metric']} | "
                f"{w['ref']:.4g} | "
                f"{w['new']:.4g} | {sd:.3g} | {w['ratio']:.2f} | {verdict} |"
            )
            if worst_all is None or w["ratio"] > worst_all[1]["ratio"]:
                worst_all = (study, w)
        for idx, metric, ma, mb, ratio in res["outside"]:
            print(f"|   outside | | | {_fmt_row(idx)}: {metric} | {ma:.4g} | {mb:.4g} | | {ratio:.2f} | |")
        for m in res["missing"]:
            print(f"|   missing row | | | {m} | | | | | |")
        for c, k, d in res["differing_without_spread"]:
            print(f"|   no spread | | | {c}: {k} rows differ (max |diff| {d:.3g}) | | | | | (not judged) |")
    extra = sorted(set(new) - set(ref))
    if extra:
        print(f"\nstudies only in {a.results}: {', '.join(extra)}")
    if worst_all:
        s, w = worst_all
        print(
            f"\nworst cell: {s} / {_fmt_row(w['row'])} / {w['metric']}: {w['ref']:.4g} -> {w['new']:.4g} "
            f"({w['ratio']:.2f} seed sd)"
        )
    if compared == 0:
        ok = False
    print(
        f"\n{'every study agrees within the seeds spread' if ok else 'NOT every study agrees'} "
        f"({compared} of {len(ref)} studies compared)"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
