"""Wall time of each study from Snakemake's own logs (``.snakemake/log/*.snakemake.log``).

Each Snakemake invocation logs its jobs and ends with ``Elapsed time: H:MM:SS``. This script
attributes every invocation to the studies whose cells (``results/<study>/...``) it produced and
sums, per study, its latest complete invocation (every scheduled job done) and the incomplete
invocations right before it. Jobs shared by
several studies (demos, warped demos) run in the invocation of the first study that needs them and
count there.

    python workflow/scripts/study_wall_times.py [--logs .snakemake/log] [--out results/study_wall_times.md]
"""

from __future__ import annotations

import argparse
import collections
import re
from datetime import timedelta
from pathlib import Path

_ELAPSED = re.compile(r"^Elapsed time: (?:(\d+) days?, )?(\d+):(\d\d):(\d\d(?:\.\d+)?)", re.M)
_OUTPUT = re.compile(r"^\s+output: (.+)$", re.M)
_DONE = re.compile(r"^(\d+) of (\d+) steps \(\d+%\) done", re.M)
_NOT_STUDIES = {"demos", "warped", "aligned", "policies", "logs", "benchmarks", "mlflow", "mlartifacts", ".hydra"}


def parse_log(text: str) -> dict | None:
    """``{"elapsed": timedelta, "studies": Counter, "done": int, "total": int}`` of one log, or None."""
    m = _ELAPSED.findall(text)
    if not m:
        return None
    d, h, mi, s = m[-1]
    elapsed = timedelta(days=int(d or 0), hours=int(h), minutes=int(mi), seconds=float(s))
    studies: collections.Counter = collections.Counter()
    for line in _OUTPUT.findall(text):
        for path in line.split(", "):
            parts = Path(path.strip()).parts
            if len(parts) >= 3 and parts[0] == "results" and parts[1] not in _NOT_STUDIES:
                studies[parts[1]] += 1
    done = _DONE.findall(text)
    n_done, n_total = (int(done[-1][0]), int(done[-1][1])) if done else (0, 0)
    return {"elapsed": elapsed, "studies": studies, "done": n_done, "total": n_total}


def _fmt(td: timedelta) -> str:
    s = int(round(td.total_seconds()))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def table(logs: list[Path]) -> str:
    """Markdown table: per study, the Elapsed time and jobs of the runs that produced its results.

    Those are its latest complete invocation (last progress line ``N of N steps``) and the
    incomplete invocations right before it, which it completed (e.g. a run with a failed cell and
    the rerun of that cell); older runs are not counted.
    """
    per: dict[str, list[dict]] = {}
    for f in sorted(logs):  # Snakemake names its logs by start time
        info = parse_log(f.read_text(errors="replace"))
        if info is None or not info["studies"]:
            continue
        per.setdefault(", ".join(sorted(info["studies"])), []).append(info)
    lines = ["| study | Snakemake runs | jobs | wall time (Elapsed time, summed) |", "| --- | --- | --- | --- |"]
    total, jobs = timedelta(), 0
    for name, runs in per.items():
        done = [i for i, r in enumerate(runs) if r["total"] and r["done"] == r["total"]]
        if done:  # the last complete run and the incomplete runs right before it (which it completed)
            end = done[-1]
            start = max([i + 1 for i in done[:-1]] or [0])
            chain, note = runs[start : end + 1], ""
        else:
            chain, note = runs, " (incomplete)"
        el = sum((r["elapsed"] for r in chain), timedelta())
        n = sum(r["done"] for r in chain)
        lines.append(f"| `{name}` | {len(chain)} | {n}{note} | {_fmt(el)} |")
        total += el
        jobs += n
    lines.append(f"| all of the above | {sum(len(r) for r in per.values())} | {jobs} | {_fmt(total)} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", default=".snakemake/log", help="directory of Snakemake's *.snakemake.log files")
    ap.add_argument("--out", default="results/study_wall_times.md")
    args = ap.parse_args(argv)
    logs = list(Path(args.logs).glob("*.snakemake.log"))
    if not logs:
        raise SystemExit(f"no Snakemake logs in {args.logs}: run a study first (snakemake results/<study>/summary.csv)")
    text = table(logs)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
