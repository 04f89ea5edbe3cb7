"""Helpers the test modules share: a copy of the repository to run the workflow in, Snakemake on the
`ci` profile in such a copy, and the MLflow runs of a store.

``tests`` is on pytest's ``pythonpath`` (pyproject.toml), so a test module imports them with
``from helpers import copy_repo``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

#: The repository the tests run from.
REPO = Path(__file__).resolve().parents[1]


def copy_repo(dst: Path) -> Path:
    """Copy what the workflow needs (Snakefile, conf, workflow, lfd, pyproject.toml) into ``dst``, with
    ``profiles`` linked to ``workflow/profiles`` and an empty ``results``; returns ``dst``."""
    ignore = shutil.ignore_patterns(".venv", "results", ".snakemake", ".git", ".hypothesis", "*.egg-info")
    for name in ("Snakefile", "conf", "workflow", "lfd", "pyproject.toml"):
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dst / name, ignore=ignore, symlinks=True)
        else:
            shutil.copy2(src, dst / name)
    os.symlink("workflow/profiles", dst / "profiles")
    (dst / "results").mkdir()
    return dst


def run_snakemake(cwd: Path, *args, timeout=1800, env=None) -> subprocess.CompletedProcess:
    """``snakemake --workflow-profile workflow/profiles/ci *args`` in ``cwd`` with this interpreter
    (its directory first on ``PATH``), ``env`` over the environment; output captured as text."""
    env = {**os.environ, **(env or {})}
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    cmd = [sys.executable, "-m", "snakemake", "--workflow-profile", "workflow/profiles/ci", *args]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def mlflow_runs(db: Path, experiment: str | None = None, filter_string: str = "", deleted: bool = False) -> list:
    """Runs of one MLflow experiment (all experiments when ``experiment`` is None), read with MlflowClient."""
    from mlflow import MlflowClient
    from mlflow.entities import ViewType

    view = ViewType.ALL if deleted else ViewType.ACTIVE_ONLY
    client = MlflowClient(f"sqlite:///{db}")
    if experiment is None:
        ids = [e.experiment_id for e in client.search_experiments(view_type=view)]
    else:
        exp = client.get_experiment_by_name(experiment)
        ids = [] if exp is None else [exp.experiment_id]
    return list(client.search_runs(ids, filter_string, run_view_type=view, max_results=50000)) if ids else []
