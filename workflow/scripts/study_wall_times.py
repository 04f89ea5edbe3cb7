"""Wall time of each study from Snakemake's own logs (``.snakemake/log/*.snakemake.log``).

Each Snakemake invocation logs its jobs and ends with ``Elapsed time: H:MM:SS``. This script
attributes every invocation to the studies whose cells (``results/<study>/...``) it produced and
reports, per study, its latest complete invocation (every scheduled job done). Jobs shared by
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
    """Markdown table: per study, the Elapsed time and jobs of its latest complete invocation.

    A complete invocation is one whose last progress line reads ``N of N steps``; earlier
    invocations of the same study (failed ones, or ones whose results a later run replaced) are
    counted in the ``runs`` column only.
    """
    per: dict[str, list[dict]] = {}
    for f in sorted(logs):  # Snakemake names its logs by start time
        info = parse_log(f.read_text(errors="replace"))
        if info is None or not info["studies"]:
            continue
        per.setdefault(", ".join(sorted(info["studies"])), []).append(info)
    lines = ["| study | Snakemake runs | jobs (latest complete run) | wall time (its Elapsed time) |",
             "| --- | --- | --- | --- |"]
    total, jobs = timedelta(), 0
    for name, runs in per.items():
        complete = [r for r in runs if r["total"] and r["done"] == r["total"]]
        last = complete[-1] if complete else runs[-1]
        note = "" if complete else " (incomplete)"
        lines.append(f"| `{name}` | {len(runs)} | {last['done']}{note} | {_fmt(last['elapsed'])} |")
        total += last["elapsed"]
        jobs += last["done"]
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
