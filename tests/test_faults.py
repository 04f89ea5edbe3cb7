"""Faults a workflow must survive: killed jobs, concurrent MLflow writers, reruns."""

import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import copy_repo, mlflow_runs

REPO = Path(__file__).resolve().parents[1]


def _env():
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    return env


def _stage(cwd, *args, check=True):
    r = subprocess.run(
        [sys.executable, "-m", "lfd", *args], cwd=cwd, env=_env(), capture_output=True, text=True, timeout=600
    )
    if check:
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return r


@pytest.mark.workflow
def test_killed_job_leaves_nothing_finished_and_rerun_completes(tmp_path):
    wd = copy_repo(tmp_path)
    target = "results/ci/sculpt_table1/table1.csv"
    cmd = [sys.executable, "-m", "snakemake", "--workflow-profile", "workflow/profiles/ci", target]
    p = subprocess.Popen(
        cmd, cwd=wd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    # wait until a job is running (its log exists), then SIGKILL the whole group
    deadline = time.time() + 300
    while time.time() < deadline and not list((wd / "results/ci/logs").glob("synth/sculpt/*.log")):
        time.sleep(0.2)
    time.sleep(1.0)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    # whatever exists must be complete: every demo file that exists loads
    from lfd.data import load_demo

    for f in (wd / "results/ci/demos").rglob("*.npz"):
        load_demo(f)
    assert not list((wd / "results/ci").rglob("table1.csv"))
    # snakemake completes the work (the lock of the killed run is stale)
    r = subprocess.run([*cmd, "--unlock"], cwd=wd, env=_env(), capture_output=True, text=True)
    r = subprocess.run(cmd, cwd=wd, env=_env(), capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    runs = mlflow_runs(wd / "results/ci/mlflow.db", filter_string="tags.`lfd.cell` = 'method=lr,seed=0'")
    assert [r.info.status for r in runs] == ["FINISHED"]


def _writer(args):
    uri, art, study, cell, n = args
    from types import SimpleNamespace

    from lfd import tracking

    t = SimpleNamespace(enabled=True, tracking_uri=uri, artifact_dir=art, git_rev="test")
    with tracking.cell_run(t, study, study, cell, {"p": 1}, "h") as ml:
        for i in range(n):
            ml.log_metrics({f"m{i}": float(i)})
    return cell


@pytest.mark.parametrize("n_writers", [2, 4])
def test_concurrent_writers_to_one_fresh_store_lose_nothing(tmp_path, n_writers):
    from lfd import tracking

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    art = str(tmp_path / "art")
    tracking.init_store(uri, art, {"stress": "stress"})  # the upstream job
    ctx = mp.get_context("spawn")
    with ctx.Pool(n_writers) as pool:
        cells = pool.map(_writer, [(uri, art, "stress", f"cell{i}", 15) for i in range(n_writers)])
    runs = mlflow_runs(tmp_path / "mlflow.db", "stress", "tags.`lfd.role` = 'cell' and attributes.status = 'FINISHED'")
    assert len(runs) == n_writers == len(cells)
    assert sum(len(r.data.metrics) for r in runs) == 15 * n_writers


def test_same_config_twice_gives_identical_tables(tmp_path):
    outs = []
    for k in range(2):
        res = tmp_path / f"r{k}"
        common = [f"results_dir={res}", "budget=ci", "tracking=off"]
        _stage(REPO, "init-tracking", *common)
        _stage(REPO, "synth", *common)
        _stage(REPO, "align", *common)
        _stage(REPO, "table1", *common)
        outs.append(res)
    a = (outs[0] / "sculpt_table1/method=lr,seed=0/table1.csv").read_bytes()
    b = (outs[1] / "sculpt_table1/method=lr,seed=0/table1.csv").read_bytes()
    assert a == b
    for name in ("demo_1.npz", "demo_3.npz"):
        za = np.load(outs[0] / "demos/sculpt/seed=0" / name)
        zb = np.load(outs[1] / "demos/sculpt/seed=0" / name)
        for key in za.files:
            np.testing.assert_array_equal(za[key], zb[key])
