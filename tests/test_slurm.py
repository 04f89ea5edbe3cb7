"""The same workflow on a real (one-node, throw-away) SLURM cluster.

Starts the sandbox cluster (workflow/scripts/slurm_sandbox.sh: needs root, installs
Debian's slurm-wlm and munge), runs the Table I chain of the `ci` budget through
`snakemake --executor slurm` with MLflow behind one `mlflow server`, and a
2-point Hydra sweep through the submitit launcher, and checks both against a
local run of the same config. Skips with a reason where it cannot run.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from lfd.mlflow_server import get_json, loopback_server

from helpers import copy_repo

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "workflow/scripts/slurm_sandbox.sh"


def _can_run():
    if os.geteuid() != 0:
        return "needs root to install slurm-wlm/munge and start the daemons"
    if shutil.which("apt-get") is None and shutil.which("slurmctld") is None:
        return "no apt-get to install slurm-wlm"
    import importlib.util

    for plugin in ("hydra_plugins.hydra_submitit_launcher", "snakemake_executor_plugin_slurm"):
        try:
            found = importlib.util.find_spec(plugin) is not None
        except ModuleNotFoundError:  # its parent package is missing
            found = False
        if not found:
            return f"cluster plugin {plugin} not installed; pip install -e '.[test]'"
    return None


pytestmark = [pytest.mark.slurm, pytest.mark.slow, pytest.mark.skipif(_can_run() is not None, reason=str(_can_run()))]


@pytest.fixture(scope="module")
def cluster():
    # munged runs as user munge: its directories must not sit below pytest's
    # root-only (0700) temporary directory
    state = Path(tempfile.mkdtemp(prefix="lfd-slurm-", dir="/tmp"))
    state.chmod(0o755)
    env = dict(os.environ, LFD_SLURM_DIR=str(state))
    r = subprocess.run(["bash", str(SCRIPT), "start"], env=env, capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        pytest.skip(f"the sandbox cluster did not start: {r.stderr[-800:]}")
    env["SLURM_CONF"] = str(state / "etc/slurm.conf")
    env["PATH"] = f"{state / 'bin'}{os.pathsep}{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    try:
        yield env
    finally:
        subprocess.run(["bash", str(SCRIPT), "stop"], env=env, capture_output=True, text=True, timeout=120)
        shutil.rmtree(state, ignore_errors=True)


def _run(cmd, cwd, env, timeout=1200):
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return r


def test_workflow_and_sweep_on_slurm_match_local(cluster, tmp_path):
    target = "results/ci/sculpt_table1/table1.csv"
    (tmp_path / "local").mkdir()
    local = copy_repo(tmp_path / "local")
    env_local = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    _run([sys.executable, "-m", "snakemake", "--workflow-profile", "workflow/profiles/ci", target], local, env_local)

    (tmp_path / "slurm").mkdir()
    remote = copy_repo(tmp_path / "slurm")
    with loopback_server(f"sqlite:///{remote}/results/mlflow_server.db", cwd=remote, env=cluster, timeout_s=120) as uri:
        env = dict(cluster, MLFLOW_TRACKING_URI=uri)
        r = _run(
            [sys.executable, "-m", "snakemake", "--workflow-profile", "workflow/profiles/slurm_ci", target], remote, env
        )
        assert "slurm" in (r.stdout + r.stderr).lower()
        # identical tables from SLURM and from the local run
        assert (remote / target).read_bytes() == (local / target).read_bytes()
        cell = "results/ci/sculpt_table1/method=lr,seed=0/table1.csv"
        assert (remote / cell).read_bytes() == (local / cell).read_bytes()
        # the MLflow runs went to the server, one finished run for the cell
        # looked up by the study's experiment name (ids depend on how many studies the store holds)
        exp = get_json(uri + "/api/2.0/mlflow/experiments/get-by-name?experiment_name=sculpt_table1", timeout=30)
        body = {
            "experiment_ids": [exp["experiment"]["experiment_id"]],
            "filter": "tags.`lfd.cell` = 'method=lr,seed=0'",
            "max_results": 50,
        }
        runs = get_json(uri + "/api/2.0/mlflow/runs/search", body, timeout=30).get("runs", [])
        assert [r["info"]["status"] for r in runs] == ["FINISHED"]
        metrics = {m["key"]: m["value"] for m in runs[0]["data"]["metrics"]}
        local_metrics = json.loads((local / "results/ci/sculpt_table1/method=lr,seed=0/metrics.json").read_text())[
            "metrics"
        ]
        assert metrics["mse_normal_Demo1"] == pytest.approx(local_metrics["mse_normal_Demo1"], rel=1e-12)

        # a 2-point Hydra sweep through the submitit launcher
        sweep = [
            sys.executable,
            "-m",
            "lfd",
            "synth",
            "-m",
            "seed=5,6",
            "budget=ci",
            "tracking=off",
            "hydra/launcher=lfd_slurm",
            "hydra.launcher.timeout_min=10",
            "hydra.launcher.mem_gb=1",
            f"hydra.sweep.dir={tmp_path / 'sweep'}",
        ]
        _run(sweep, remote, env)
        _run(
            [
                sys.executable,
                "-m",
                "lfd",
                "synth",
                "-m",
                "seed=5,6",
                "budget=ci",
                "tracking=off",
                f"hydra.sweep.dir={tmp_path / 'sweep_local'}",
            ],
            local,
            env_local,
        )
        for seed in (5, 6):
            for k in (1, 2, 3):
                a = np.load(remote / f"results/ci/demos/sculpt/seed={seed}/demo_{k}.npz")
                b = np.load(local / f"results/ci/demos/sculpt/seed={seed}/demo_{k}.npz")
                np.testing.assert_array_equal(a["f_N"], b["f_N"])
