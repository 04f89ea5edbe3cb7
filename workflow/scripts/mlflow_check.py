"""Check an lfd MLflow store as a user would browse it: every study, its cells and its tables.

Starts ``mlflow server`` on 127.0.0.1 (in its own process group, stopped by that group's id)
against ``results/mlflow.db``. Through the REST API it counts, per study (one MLflow experiment
each), the finished cell runs and compares them with the cells on disk
(``results/<study>/*/{results,errors,table1}.csv``), and lists the files logged to the study's
parent run (its tables and figures). With Debian's ``chromium`` it also opens each study's runs
page headless and saves a screenshot to ``results/mlflow_ui/<study>.png``.

Usage::

    python workflow/scripts/mlflow_check.py [--results results] [--no-browser]

Prints one row per study and exits 1 if a study's cells on disk and in MLflow disagree.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from contextlib import ExitStack
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from lfd.mlflow_server import get_json as _get, headless_chromium_flags, loopback_server  # noqa: E402

CELL_FILES = ("results.csv", "errors.csv", "table1.csv")


def _search(base: str, exp_id: str, filt: str) -> list[dict]:
    runs, token = [], None
    while True:
        body = {"experiment_ids": [exp_id], "filter": filt, "max_results": 1000, "run_view_type": "ACTIVE_ONLY"}
        if token:
            body["page_token"] = token
        out = _get(base + "/api/2.0/mlflow/runs/search", body)
        runs += out.get("runs", [])
        token = out.get("next_page_token")
        if not token:
            return runs


def _artifacts(base: str, run_id: str, path: str = "files") -> list[str]:
    url = f"{base}/api/2.0/mlflow/artifacts/list?run_id={run_id}&path={path}"
    try:
        return sorted(Path(f["path"]).name for f in _get(url).get("files", []))
    except OSError:
        return []


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default="results", help="results directory holding mlflow.db (default: results)")
    ap.add_argument("--no-browser", action="store_true", help="skip the Chromium screenshots")
    args = ap.parse_args(argv)
    res = Path(args.results).resolve()
    db = res / "mlflow.db"
    if not db.exists():
        print(f"mlflow_check: {db} not found: run the workflow first (snakemake)", file=sys.stderr)
        return 2
    chromium = None if args.no_browser else (shutil.which("chromium") or shutil.which("chromium-browser"))
    with ExitStack() as stack:
        try:
            base = stack.enter_context(loopback_server(f"sqlite:///{db}", cwd=res.parent))
        except RuntimeError as exc:  # the server did not start
            print(f"mlflow_check: {exc}", file=sys.stderr)
            return 2
        return _check(base, res, chromium)


def _check(base: str, res: Path, chromium: str | None) -> int:
    """Print one row per study; the number of studies whose cells on disk and in MLflow differ."""
    bad = 0
    exps = _get(base + "/api/2.0/mlflow/experiments/search", {"max_results": 1000}).get("experiments", [])
    print(f"{'study':22s} {'cells on disk':>13s} {'finished runs':>13s}  parent-run files")
    for e in sorted(exps, key=lambda e: e["name"]):
        if e["name"] == "Default":
            continue
        study_dir = res / e["name"]
        on_disk = sum(1 for d in study_dir.glob("*") if d.is_dir() and any((d / f).exists() for f in CELL_FILES))
        cells = _search(base, e["experiment_id"], "tags.`lfd.role` = 'cell' and attributes.status = 'FINISHED'")
        parents = _search(base, e["experiment_id"], "tags.`lfd.role` = 'parent'")
        files = _artifacts(base, parents[0]["info"]["run_id"]) if parents else []
        tables = [f for f in files if f.endswith((".md", ".csv"))]
        flag = "" if on_disk == len(cells) else "   <-- differ"
        bad += bool(flag)
        print(f"{e['name']:22s} {on_disk:13d} {len(cells):13d}  {', '.join(tables) or '-'}{flag}")
        if chromium and cells:
            shot = res / "mlflow_ui" / f"{e['name']}.png"
            shot.parent.mkdir(exist_ok=True)
            with tempfile.TemporaryDirectory() as prof:
                flags = [*headless_chromium_flags(prof), f"--screenshot={shot}"]
                subprocess.run([chromium, *flags, f"{base}/#/experiments/{e['experiment_id']}/runs"],
                               capture_output=True, text=True, timeout=180)
    if chromium:
        print(f"screenshots: {res / 'mlflow_ui'}/<study>.png")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
