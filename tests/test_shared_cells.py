"""Identical cells of different studies are computed once.

A deformable cell's identity (lfd.config.cell_identity) is its config less what only names,
lists or reports a study. The workflow computes a cell two studies share once (the
execute_shared_<task> job) and each study copies it (share_from=..., which checks the identity)
and logs its own MLflow run.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lfd.cli_errors import compose_config
from lfd.config import cell_identity, config_hash

REPO = Path(__file__).resolve().parents[1]


def _cell(*extra):
    return compose_config(["task=rope", "method=ours", "scene='length_m=1.6'", "seed=0", *extra])


# ------------------------------------------------------------------------------ identity
def test_the_same_cell_of_two_studies_has_one_identity():
    a, b = _cell("study=rope_tighten"), _cell("study=rope_gain_prior")
    assert config_hash(a) != config_hash(b)  # the configs differ (study name, paper numbers, variants)
    assert cell_identity(a) == cell_identity(b)
    # ... but not where the result can differ
    for other in (
        ["study=rope_tighten", "method=teacher"],
        ["study=rope_tighten", "seed=1"],
        ["study=rope_tighten", "study.stages=[tighten]", "task.params.friction=0.6"],
        ["study=rope_tighten", "study.voxel_m=0.02"],
        ["study=rope_tighten", "study.seeds=[1,2]"],
    ):
        assert cell_identity(_cell(*other)) != cell_identity(a), other
    assert cell_identity(_cell("study=rope_tighten", "share_from=/x", "results_dir=/y")) == cell_identity(a)


# ------------------------------------------------------------------ the workflow's plan
def _dry_run(*config):
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    r = subprocess.run(
        [sys.executable, "-m", "snakemake", "-n", "-p", "--config", *config],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return r.stdout + r.stderr


@pytest.mark.workflow
def test_identical_cells_across_studies_are_computed_by_one_job():
    out = _dry_run(
        'overrides=["budget=full","study.seeds=[0]"]',
        "--",
        "results/rope_tighten/summary.csv",
        "results/rope_gain_prior/summary.csv",
        "results/rope_sigma_sweep/summary.csv",
    )
    shells = [ln for ln in out.splitlines() if ln.startswith("Shell command: python -m lfd batch execute")]
    computed, copied = [], []
    for sh in shells:
        study = re.search(r"study=(\w+) ", sh.split("--cell")[0])  # the shared job has no study of its own
        for cell in re.findall(r'--cell "([^"]*)"', sh):
            scene = re.search(r"scene='([^']*)'", cell).group(1)
            variant = re.search(r"method.variant='([^']*)'", cell)
            method = variant.group(1) if variant else re.search(r"\b(method=\w+)", cell).group(1)
            (copied if "share_from=" in cell else computed).append(
                (scene, method, study.group(1) if study else "shared")
            )
    # ours, teacher and GMR on the 160 cm rope are in two or three of these studies: computed once
    for method in ("method=ours", "method=teacher", "method=gmr"):
        assert [c for c in computed if c[:2] == ("length_m=1.6", method)] == [("length_m=1.6", method, "shared")]
    assert ("length_m=1.6", "method=ours", "rope_sigma_sweep") in copied
    assert ("length_m=1.6", "method=ours", "rope_gain_prior") in copied
    assert ("length_m=1.6", "method=ours", "rope_tighten") in copied
    # a cell only one study has is computed by that study
    assert ("length_m=1.6", "method=ours,sigma=0.1", "rope_sigma_sweep") in computed
    assert ("length_m=2.0", "method=ours", "rope_tighten") in computed or (
        "length_m=2",
        "method=ours",
        "rope_tighten",
    ) in computed


# ----------------------------------------------------------------------- the copy itself
def _lfd(*args, check=True):
    r = subprocess.run([sys.executable, "-m", "lfd", *args], cwd=REPO, capture_output=True, text=True, timeout=900)
    if check:
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return r


def test_a_shared_cell_is_copied_checked_and_tracked_in_each_study(tmp_path):
    from mlflow import MlflowClient

    from lfd import tracking

    res = tmp_path / "res"
    common = [f"results_dir={res}", "budget=ci", "task=whiteboard", "seed=0", "task.n_demos=2"]
    for stage in ("synth", "warp"):
        _lfd(stage, *common, "tracking=off")
    shared = res / "cells/whiteboard/default,method=ours,seed=0,id=test"
    _lfd(
        "execute", *common, "study=whiteboard_erase", "method=ours", "tracking=off", f"paths.scene_cell_dir='{shared}'"
    )
    info = tracking.init_store(
        f"sqlite:///{res}/mlflow.db",
        str(res / "mlartifacts"),
        {"whiteboard_erase": "whiteboard_erase", "whiteboard_gain_prior": "whiteboard_gain_prior"},
    )
    (res / "mlflow").mkdir()
    (res / "mlflow/init.json").write_text(json.dumps(info))
    for study in ("whiteboard_erase", "whiteboard_gain_prior"):
        r = _lfd("execute", *common, f"study={study}", "method=ours", f"share_from='{shared}'")
        assert "copied from" in r.stdout + r.stderr
        cell = res / study / "default,method=ours,seed=0"
        assert (cell / "results.csv").read_bytes() == (shared / "results.csv").read_bytes()
        a, b = np.load(cell / "plan.npz"), np.load(shared / "plan.npz")
        assert sorted(a.files) == sorted(b.files) and all(np.array_equal(a[k], b[k]) for k in a.files)
        m, src = json.loads((cell / "metrics.json").read_text()), json.loads((shared / "metrics.json").read_text())
        assert m["metrics"] == src["metrics"] and m["cell_identity"] == src["cell_identity"]
        assert m["computed_in"] == str(shared)
        assert (cell / "erase_before_after.png").exists()
        client = MlflowClient(f"sqlite:///{res}/mlflow.db")
        exp = client.get_experiment_by_name(study)
        runs = client.search_runs([exp.experiment_id], "tags.`lfd.role` = 'cell'")
        assert len(runs) == 1 and runs[0].data.tags["lfd.computed_in"] == str(shared)
        assert runs[0].data.metrics["erase.erased_fraction"] == pytest.approx(src["metrics"]["erase.erased_fraction"])
    # a cell of another configuration is not copied: one line says why
    r = _lfd("execute", *common, "study=whiteboard_erase", "method=kinematic", f"share_from='{shared}'", check=False)
    assert r.returncode == 1
    assert "holds a cell of another configuration" in r.stderr and "it was not copied" in r.stderr
    assert not (res / "whiteboard_erase/default,method=kinematic,seed=0/results.csv").exists()


@pytest.mark.workflow
def test_sharing_can_be_turned_off_to_compare():
    out = _dry_run(
        'overrides=["budget=full","study.seeds=[0]"]',
        "share_cells=0",
        "--",
        "results/rope_tighten/summary.csv",
        "results/rope_gain_prior/summary.csv",
    )
    assert "execute_shared_rope" not in out and "share_from=" not in out
    assert "execute_rope_gain_prior" in out
