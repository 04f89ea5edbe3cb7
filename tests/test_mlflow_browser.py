"""MLflow browsing as a user would: `mlflow server` on loopback + headless Chromium.

Runs where Debian's `chromium` is installed (bootstrap installs it when run as
root); skips with a reason elsewhere.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lfd.mlflow_server import get_json, headless_chromium_flags, loopback_server

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.workflow,
    pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium; bootstrap does it as root)"),
]


@pytest.fixture
def mlflow_server(ci_run):
    try:
        with loopback_server(f"sqlite:///{ci_run / 'results/mlflow.db'}", cwd=ci_run, timeout_s=120) as base:
            yield base
    except RuntimeError as exc:
        pytest.fail(str(exc))


def test_runs_params_and_metrics_through_rest_and_browser(mlflow_server, tmp_path):
    base = mlflow_server
    exp = get_json(base + "/api/2.0/mlflow/experiments/get-by-name?experiment_name=sculpt_interp")["experiment"]
    runs = get_json(base + "/api/2.0/mlflow/runs/search", {"experiment_ids": [exp["experiment_id"]], "max_results": 100})["runs"]
    cells = {r["info"]["run_name"]: r for r in runs if any(t["key"] == "lfd.role" and t["value"] == "cell" for t in r["data"].get("tags", []))}
    assert "method=lwpr,seed=0" in cells and len(cells) == 6
    run = cells["method=lwpr,seed=0"]
    metrics = {m["key"]: m["value"] for m in run["data"]["metrics"]}
    params = {p["key"]: p["value"] for p in run["data"]["params"]}
    assert "E_n" in metrics and "E_p" in metrics
    assert params["method.name"] == "lwpr" and "chosen.normal.init_D" in params
    # the page a user opens
    shot = REPO / "results" / "mlflow_ui_sculpt_interp.png"
    shot.parent.mkdir(exist_ok=True)
    url = f"{base}/#/experiments/{exp['experiment_id']}/runs"
    flags = headless_chromium_flags(tmp_path / 'chrome', virtual_time_ms=25_000)
    dom = subprocess.run([CHROMIUM, *flags, "--dump-dom", url], capture_output=True, text=True, timeout=180).stdout
    subprocess.run([CHROMIUM, *flags, f"--screenshot={shot}", url], capture_output=True, text=True, timeout=180)
    assert "method=lwpr,seed=0" in dom or "sculpt_interp" in dom, dom[:2000]
    assert shot.exists() and shot.stat().st_size > 10_000


def test_store_check_script_agrees_with_the_cells_on_disk(ci_run):
    """`make mlflow-check` on the ci store: every study's finished cell runs match its cells on disk."""
    r = subprocess.run([sys.executable, str(REPO / "workflow/scripts/mlflow_check.py"), "--results", str(ci_run / "results"),
                        "--no-browser"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = {ln.split()[0]: ln.split()[1:3] for ln in r.stdout.splitlines()[1:] if ln.strip()}
    assert rows["whiteboard_erase"] == ["3", "3"] and rows["sculpt_interp"] == ["6", "6"]
    assert "whiteboard.md" in next(ln for ln in r.stdout.splitlines() if ln.startswith("whiteboard_erase"))
