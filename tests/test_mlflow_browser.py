"""MLflow browsing as a user would: `mlflow server` on loopback + headless Chromium.

Runs where Debian's `chromium` is installed (bootstrap installs it when run as
root); skips with a reason elsewhere.
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lfd.mlflow_server import get_json, loopback_server

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.workflow,
    pytest.mark.skipif(
        CHROMIUM is None,
        reason="Debian's chromium is not installed (apt-get install chromium; bootstrap does it as root)",
    ),
]


@pytest.fixture
def mlflow_server(ci_run):
    try:
        with loopback_server(f"sqlite:///{ci_run / 'results/ci/mlflow.db'}", cwd=ci_run, timeout_s=120) as base:
            yield base
    except RuntimeError as exc:
        pytest.fail(str(exc))


def test_cells_are_top_level_runs_with_their_method_scene_seed_and_metrics(mlflow_server):
    base = mlflow_server
    exp = get_json(base + "/api/2.0/mlflow/experiments/get-by-name?experiment_name=sculpt_interp")["experiment"]
    runs = get_json(
        base + "/api/2.0/mlflow/runs/search", {"experiment_ids": [exp["experiment_id"]], "max_results": 100}
    )["runs"]
    tags = {r["info"]["run_name"]: {t["key"]: t["value"] for t in r["data"].get("tags", [])} for r in runs}
    cells = {r["info"]["run_name"]: r for r in runs if tags[r["info"]["run_name"]].get("lfd.role") == "cell"}
    assert "method=lwpr,seed=0" in cells and len(cells) == 6
    run = cells["method=lwpr,seed=0"]
    metrics = {m["key"]: m["value"] for m in run["data"]["metrics"]}
    params = {p["key"]: p["value"] for p in run["data"]["params"]}
    assert "E_n" in metrics and "E_p" in metrics
    assert params["method.name"] == "lwpr" and "chosen.normal.init_D" in params
    # not nested (MLflow's runs table hides nested runs behind a collapsed parent), tagged for its columns
    cell_tags = tags["method=lwpr,seed=0"]
    assert "mlflow.parentRunId" not in cell_tags
    assert (cell_tags["method"], cell_tags["scene"], cell_tags["seed"]) == ("lwpr", "default", "0")
    study_run = tags["sculpt_interp: study table"]
    assert cell_tags["lfd.study_run_id"] and study_run["lfd.role"] == "parent"
    assert study_run["mlflow.note.content"].startswith("# 000 Table II")  # the study's table on its overview
    etags = {t["key"]: t["value"] for t in exp["tags"]}
    assert "# 000 Table II" in etags["mlflow.note.content"]  # and above the experiment's runs
    assert cell_tags["mlflow.note.content"].startswith("Cell method=lwpr,seed=0")
    figs = get_json(base + f"/api/2.0/mlflow/artifacts/list?run_id={run['info']['run_id']}&path=figures")["files"]
    assert [f["path"] for f in figs] == ["figures/execution.png"]
    view = json.loads(json.loads(etags["mlflow.sharedViewState.cells"])["state"])
    assert view["selectedColumns"] == ["tags.`method`", "tags.`scene`", "tags.`seed`", "metrics.`E_n`", "metrics.`E_p`"]


def test_make_mlflow_check_reads_the_numbers_off_the_pages(ci_run):
    """`make mlflow-check` on the ci store: cells on disk match the runs, and each study's page shows them."""
    r = subprocess.run(
        [
            sys.executable,
            str(REPO / "workflow/scripts/mlflow_check.py"),
            "--results",
            str(ci_run / "results/ci"),
            "--page",
            "sculpt_interp",
            "--page",
            "whiteboard_erase",
        ],
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    rows = {
        ln.split()[0]: ln.split()[1:3]
        for ln in lines[1:]
        if ln.strip() and not ln.startswith((" ", "pages", "screenshots"))
    }
    assert rows["whiteboard_erase"] == ["5", "5"] and rows["sculpt_interp"] == ["6", "6"]
    assert "whiteboard.md" in next(ln for ln in lines if ln.startswith("whiteboard_erase"))
    page = next(ln for ln in lines if ln.strip().startswith("sculpt_interp") and "page shows" in ln)
    # the first cell by name, its method, scene, seed and metric values, read off the rendered page
    run = json.loads((ci_run / "results/ci/sculpt_interp/method=gwdl,order=1,seed=0/metrics.json").read_text())[
        "metrics"
    ]
    assert "row of 'method=gwdl,order=1,seed=0', method=gwdl,order=1, scene=default, seed=0" in page
    assert f"E_n={run['E_n']:.6g}" in page
    assert "methods gwdl,order=1, gwdl,order=2, gwdl,order=3, lr, lwpr, lwr" in page
    assert "table '000 Table II, Fig. 4: sculpt_interp' rendered (table2.md" in page
    assert "units in the description (E_n in m^2)" in page and "figure figures/execution.png on the cell's page" in page
    assert "page shows" in next(ln for ln in lines if ln.strip().startswith("whiteboard_erase") and "page" in ln)
    home = next(ln for ln in lines if ln.strip().startswith("home"))
    assert "page shows: the experiments list (model-training view) with 7 studies" in home
    store = [ln.strip() for ln in lines if ln.startswith("  ok") or ln.startswith("  FAIL")]
    assert len(store) == 3 and all(ln.startswith("ok") for ln in store), store
    for shot in ("home", "sculpt_interp", "sculpt_interp_table", "sculpt_interp_cell"):
        assert (ci_run / f"results/ci/mlflow_check/{shot}.png").stat().st_size > 10_000


def test_the_store_check_without_a_browser(ci_run):
    r = subprocess.run(
        [
            sys.executable,
            str(REPO / "workflow/scripts/mlflow_check.py"),
            "--results",
            str(ci_run / "results/ci"),
            "--no-browser",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "page" not in r.stdout and "ok   reruns leave nothing behind" in r.stdout
