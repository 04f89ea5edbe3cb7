"""MLflow conventions, in one place.

* Store: ``tracking.tracking_uri`` (default ``sqlite:///results/mlflow.db``),
  artifacts under ``tracking.artifact_dir`` (set when an experiment is
  created). ``MLFLOW_TRACKING_URI`` in the environment wins, so cluster jobs
  can point at one ``mlflow server``.
* One MLflow experiment per study, one run per cell, one parent run per study
  (created by :func:`init_store`, the upstream ``init-tracking`` job, so that
  parallel first writers never race on the sqlite schema migration).
* A cell run is tagged ``lfd.study``, ``lfd.cell``, ``lfd.config_hash`` and
  ``lfd.git_rev``. Rerunning a cell deletes its previous run first, so MLflow
  holds exactly one run per cell, like the files on disk.
* Tables are logged with ``mlflow.log_table`` under a fixed name *after* the
  previous run is gone, so a rerun replaces instead of appending.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import subprocess
from pathlib import Path
from typing import Any, Iterator

log = logging.getLogger(__name__)

__all__ = ["init_store", "cell_run", "study_parent_run", "git_revision", "resolve_uri"]

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")


def resolve_uri(uri: str) -> str:
    """``MLFLOW_TRACKING_URI`` if set, else ``uri`` (sqlite paths made absolute)."""
    env = os.environ.get("MLFLOW_TRACKING_URI")
    if env:
        return env
    if uri.startswith("sqlite:///") and not uri.startswith("sqlite:////"):
        path = Path(uri[len("sqlite:///"):]).resolve()
        path.parent.mkdir(parents=True, exist_ok=True)
        return f"sqlite:///{path}"
    return uri


def git_revision(default: str = "unknown") -> str:
    """The git revision of the working tree (``+dirty`` if modified)."""
    try:
        root = Path(__file__).resolve().parents[1]
        rev = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        if rev.returncode != 0:
            return default
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root, capture_output=True, text=True, timeout=10)
        return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return default


def _set_tracking_uri(uri: str) -> None:
    """``mlflow.set_tracking_uri`` without its side effect on ``os.environ``.

    MLflow also exports the URI as ``MLFLOW_TRACKING_URI``, which child
    processes (Snakemake jobs started from the same process, test runs)
    would inherit and silently log to the wrong store.
    """
    import mlflow

    prev = os.environ.get("MLFLOW_TRACKING_URI")
    mlflow.set_tracking_uri(uri)
    if prev is None:
        os.environ.pop("MLFLOW_TRACKING_URI", None)
    else:
        os.environ["MLFLOW_TRACKING_URI"] = prev


def _client(uri: str):
    from mlflow.tracking import MlflowClient

    _set_tracking_uri(uri)
    return MlflowClient(tracking_uri=uri)


def _experiment_id(client, name: str, artifact_dir: str) -> str:
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        if exp.lifecycle_stage == "deleted":
            client.restore_experiment(exp.experiment_id)
        return exp.experiment_id
    art = Path(artifact_dir).resolve() / name
    art.mkdir(parents=True, exist_ok=True)
    return client.create_experiment(name, artifact_location=art.as_uri())


def init_store(tracking_uri: str, artifact_dir: str, experiments: dict[str, str]) -> dict[str, dict[str, str]]:
    """Create the store, one experiment per study and one parent run per study.

    Parameters
    ----------
    tracking_uri : str
    artifact_dir : str
        Root of the artifact store (a directory).
    experiments : dict
        study name -> MLflow experiment name.

    Returns
    -------
    dict
        study -> {"experiment_id", "parent_run_id", "experiment"}.
    """
    uri = resolve_uri(tracking_uri)
    client = _client(uri)
    out = {}
    for study, exp_name in sorted(experiments.items()):
        exp_id = _experiment_id(client, exp_name, artifact_dir)
        runs = client.search_runs(
            [exp_id],
            filter_string=f"tags.`lfd.role` = 'parent' and tags.`lfd.study` = '{study}'",
            max_results=1,
        )
        if runs:
            parent = runs[0].info.run_id
        else:
            run = client.create_run(exp_id, run_name=f"{study} (all cells)", tags={"lfd.role": "parent", "lfd.study": study})
            parent = run.info.run_id
            client.set_terminated(parent, "FINISHED")
        out[study] = {"experiment": exp_name, "experiment_id": exp_id, "parent_run_id": parent}
    return out


def _delete_previous(client, exp_id: str, study: str, cell: str) -> int:
    runs = client.search_runs(
        [exp_id],
        filter_string=f"tags.`lfd.study` = '{study}' and tags.`lfd.cell` = '{cell}'",
        max_results=1000,
    )
    for r in runs:
        client.delete_run(r.info.run_id)
    return len(runs)


@contextlib.contextmanager
def cell_run(
    tracking: Any,
    experiment: str,
    study: str,
    cell: str,
    params: dict[str, Any],
    config_hash: str,
    parent_run_id: str | None = None,
) -> Iterator[Any]:
    """Open the MLflow run of one cell (replacing any earlier run of it).

    Yields the ``mlflow`` module (or ``None`` when tracking is disabled) with
    the run active; the run ends FINISHED on success and FAILED on error.
    """
    if not tracking.enabled:
        yield None
        return
    import mlflow

    uri = resolve_uri(tracking.tracking_uri)
    client = _client(uri)
    exp_id = _experiment_id(client, experiment, tracking.artifact_dir)
    n = _delete_previous(client, exp_id, study, cell)
    if n:
        log.info("replaced %d earlier MLflow run(s) of cell %s", n, cell)
    tags = {
        "lfd.study": study,
        "lfd.cell": cell,
        "lfd.config_hash": config_hash,
        "lfd.git_rev": tracking.git_rev or git_revision(),
        "lfd.role": "cell",
    }
    mlflow.set_experiment(experiment_id=exp_id)
    with mlflow.start_run(run_name=cell, tags=tags, parent_run_id=parent_run_id) as run:
        items = [(k, v) for k, v in params.items()]
        for i in range(0, len(items), 100):
            mlflow.log_params({k: _param_str(v) for k, v in items[i : i + 100]})
        yield mlflow
    log.info("MLflow run %s (%s) logged to %s", run.info.run_id, cell, uri)


@contextlib.contextmanager
def study_parent_run(tracking: Any, init_file: str | os.PathLike, study: str) -> Iterator[Any]:
    """Reopen the parent run of ``study`` (from the init file) to log summaries."""
    if not tracking.enabled:
        yield None
        return
    import mlflow

    info = read_init(init_file, study)
    uri = resolve_uri(tracking.tracking_uri)
    _set_tracking_uri(uri)
    with mlflow.start_run(run_id=info["parent_run_id"]):
        yield mlflow


def read_init(init_file: str | os.PathLike, study: str) -> dict[str, str]:
    """Read the experiment/parent ids written by ``init-tracking``."""
    p = Path(init_file)
    if not p.exists():
        raise FileNotFoundError(f"{p} not found: run `python -m lfd init-tracking` first (Snakemake does)")
    data = json.loads(p.read_text())
    if study not in data:
        raise KeyError(f"study {study!r} is not in {p}; re-run `python -m lfd init-tracking` (known: {sorted(data)})")
    return data[study]


def _param_str(v: Any) -> str:
    s = json.dumps(v) if isinstance(v, (list, dict)) else str(v)
    return s if len(s) <= 6000 else s[:5997] + "..."
