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
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

CELL_FILES = ("results.csv", "errors.csv", "table1.csv")


def _get(url: str, data: dict | None = None) -> dict:
    req = urllib.request.Request(url, data=json.dumps(data).encode() if data is not None else None,
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read().decode() or "{}")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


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
    port = _free_port()
    env = dict(os.environ, MLFLOW_DISABLE_TELEMETRY="true", MLFLOW_SERVER_ENABLE_JOB_EXECUTION="false")
    proc = subprocess.Popen([sys.executable, "-m", "mlflow", "server", "--backend-store-uri", f"sqlite:///{db}",
                             "--host", "127.0.0.1", "--port", str(port), "--workers", "1"],
                            cwd=res.parent, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    chromium = None if args.no_browser else (shutil.which("chromium") or shutil.which("chromium-browser"))
    bad = 0
    try:
        deadline = time.time() + 180
        while True:
            try:
                urllib.request.urlopen(base + "/health", timeout=5)
                break
            except OSError:
                if time.time() > deadline:
                    print("mlflow_check: the server did not become healthy within 180 s", file=sys.stderr)
                    return 2
                time.sleep(0.5)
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
                    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                             "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-dev-shm-usage",
                             f"--user-data-dir={prof}", "--window-size=1400,900", "--virtual-time-budget=20000",
                             "--hide-scrollbars", f"--screenshot={shot}"]
                    subprocess.run([chromium, *flags, f"{base}/#/experiments/{e['experiment_id']}/runs"],
                                   capture_output=True, text=True, timeout=180)
        if chromium:
            print(f"screenshots: {res / 'mlflow_ui'}/<study>.png")
    finally:
        os.killpg(proc.pid, signal.SIGTERM)  # the CLI and its uvicorn worker
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
