"""MLflow conventions, in one place.

* Store: ``tracking.tracking_uri`` (default ``sqlite:///results/mlflow.db``),
  artifacts under ``tracking.artifact_dir`` (set when an experiment is
  created). ``MLFLOW_TRACKING_URI`` in the environment wins, so cluster jobs
  can point at one ``mlflow server``.
* One MLflow experiment per study, one run per cell and one study run per study
  (created by :func:`init_store`, the upstream ``init-tracking`` job, so that
  parallel first writers never race on the sqlite schema migration). The study
  run (``lfd.role = parent``) holds the study's summary metrics and tables; the
  cell runs are top-level runs beside it (tag ``lfd.study_run_id``), not nested
  under it: MLflow's runs table hides nested runs behind a collapsed parent.
* A cell run is tagged ``lfd.study``, ``lfd.cell``, ``lfd.config_hash``,
  ``lfd.git_rev`` and, for the runs table, ``method``, ``scene`` and ``seed``.
  Rerunning a cell deletes its previous run first, so MLflow holds exactly one
  run per cell, like the files on disk.
* Tables are logged with ``mlflow.log_table`` under a fixed name *after* the
  previous run is gone, so a rerun replaces instead of appending.
* What a person sees (:func:`publish_study_page`, run when a study's aggregate
  closes its study run): the study's markdown tables become the experiment's
  description (shown above its runs table) and the study run's description
  (its overview), and a saved view ``cells`` of the experiment lists every cell
  with its method, scene, seed and main metrics as columns
  (:func:`study_page_url`). MLflow 3's UI opens in its GenAI mode unless the URL
  (or the toggle, remembered by the browser) asks for ``workflowType=machine_learning``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any, Iterator

log = logging.getLogger(__name__)

__all__ = ["init_store", "cell_run", "study_parent_run", "publish_study_page", "study_page_url", "main_metrics",
           "git_revision", "resolve_uri", "CELLS_VIEW", "UI_MODE"]

#: the saved view of every study's experiment that shows its cells (experiment tag ``mlflow.sharedViewState.cells``)
CELLS_VIEW = "cells"
#: the URL query that opens MLflow 3's UI in its model-training mode (its default is the GenAI mode)
UI_MODE = "workflowType=machine_learning"
_VIEW_TAG = "mlflow.sharedViewState."
_NOTE = "mlflow.note.content"  # a run's or an experiment's description (markdown)
_RUN_NOTE_MAX, _EXP_NOTE_MAX = 8000, 20000  # MLflow's limits of a run tag's and an experiment tag's value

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
        name = _study_run_name(study)
        if runs:
            parent = runs[0].info.run_id
            if runs[0].info.run_name != name:  # a store from before the cells were un-nested
                client.set_tag(parent, "mlflow.runName", name)
        else:
            run = client.create_run(exp_id, run_name=name, tags={"lfd.role": "parent", "lfd.study": study})
            parent = run.info.run_id
            client.set_terminated(parent, "FINISHED")
        exp = client.get_experiment(exp_id)
        if not exp.tags.get(_NOTE):
            client.set_experiment_tag(exp_id, _NOTE, f"**{study}**: every cell of the study is a run below; its table "
                                      "appears here when the study's aggregate job has run.")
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
        **cell_tags(cell, params),
    }
    if parent_run_id:
        tags["lfd.study_run_id"] = parent_run_id
    mlflow.set_experiment(experiment_id=exp_id)
    # a top-level run, not nested under the study run: the runs table would hide it behind its parent
    with mlflow.start_run(run_name=cell, tags=tags) as run:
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
    try:
        publish_study_page(uri, info["experiment_id"] or _client(uri).get_experiment_by_name(info["experiment"]).experiment_id,
                           study, info["parent_run_id"])
    except Exception:  # the runs and their files are logged; only what the UI shows first is missing
        log.warning("could not publish the MLflow page of study %s (its runs are logged)", study, exc_info=True)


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


def _study_run_name(study: str) -> str:
    return f"{study}: study table"


def cell_tags(cell: str, params: dict[str, Any]) -> dict[str, str]:
    """The ``method``, ``scene`` and ``seed`` tags of a cell run (columns of MLflow's runs table).

    ``method`` is the method variant (``gwdl,order=3``), ``seed`` the seed, ``scene`` what is left of
    the cell's name (``length_m=1.3``, ``medium=viscoelastic``), else the ``scene`` param.

    >>> cell_tags("length_m=1.3,method=gwdl,order=3,seed=2", {"method.variant": "method=gwdl,order=3", "seed": 2})
    {'method': 'gwdl,order=3', 'scene': 'length_m=1.3', 'seed': '2'}
    """
    variant = str(params.get("method.variant") or params.get("method.name") or "")
    seed = str(params.get("seed", ""))
    rest = cell.split(",")
    for tok in [*variant.split(","), f"seed={seed}"]:
        if tok in rest:
            rest.remove(tok)
    scene = ",".join(t for t in rest if t) or str(params.get("scene") or "default")
    return {"method": variant[len("method="):] if variant.startswith("method=") else variant, "scene": scene, "seed": seed}


#: cell metrics that describe how a run went rather than its result (not columns of the cells view)
_NOT_MAIN = re.compile(r"(^|[._])(initial|train|dev)_|diverged|_done$|steps_per_s$|wall_s$|slip_time_s$|stall_fraction$")


def main_metrics(cell_keys, study_keys=(), limit: int = 12) -> list[str]:
    """The cell metrics a study reports: those its study run summarises, else the non-diagnostic ones.

    Parameters
    ----------
    cell_keys : iterable of str
        Metric keys of the cell runs.
    study_keys : iterable of str
        Metric keys of the study run (summaries named ``<cell key>.<scene>.<method>`` or
        ``<cell key>_mean.<method>...``).
    limit : int
        At most this many, in sorted order.

    >>> main_metrics(["E_n", "E_p", "dev_n", "train_mse_normal_Demo1"], ["E_n_mean.LR.sn0.8.sp1", "E_p_mean.LR.sn0.8.sp1"])
    ['E_n', 'E_p']
    >>> main_metrics(["tighten.tension_N", "tighten.initial_tension_N", "tighten.wall_s"])
    ['tighten.tension_N']
    """
    cell_keys, study_keys = sorted(set(cell_keys)), list(study_keys)
    summarised = [k for k in cell_keys if any(s.startswith((k + ".", k + "_mean")) for s in study_keys)]
    return (summarised or [k for k in cell_keys if not _NOT_MAIN.search(k)])[:limit]


def study_page_url(experiment_id: str, base: str = "") -> str:
    """URL of a study's cells view (``base`` is the server, e.g. ``http://127.0.0.1:5000``)."""
    return f"{base}/#/experiments/{experiment_id}/runs?{UI_MODE}&viewStateShareKey={CELLS_VIEW}"


def _clip(text: str, limit: int, note: str) -> str:
    """``text`` cut at a line boundary to fit ``limit`` characters, ending with ``note`` when cut."""
    if len(text) <= limit:
        return text
    cut = text[: max(0, limit - len(note) - 2)]
    return cut[: cut.rfind("\n") + 1] + "\n" + note


def _all_runs(client, exp_id: str, filt: str) -> list:
    runs, token = [], None
    while True:
        page = client.search_runs([exp_id], filter_string=filt, max_results=1000, page_token=token)
        runs += list(page)
        token = page.token
        if not token:
            return runs


def _study_markdown(client, run_id: str) -> tuple[str, list[str]]:
    """The markdown tables logged to ``files/`` of the study run, joined; and their names."""
    mds = sorted((f.path for f in client.list_artifacts(run_id, "files") if f.path.endswith(".md")),
                 key=lambda p: (Path(p).name.startswith("claims"), p))  # the study's tables before its claims
    with tempfile.TemporaryDirectory() as tmp:
        texts = [Path(client.download_artifacts(run_id, p, tmp)).read_text() for p in mds]
    return "\n\n".join(t.strip() for t in texts), [Path(p).name for p in mds]


def publish_study_page(tracking_uri: str, experiment_id: str, study: str, study_run_id: str) -> dict[str, Any]:
    """Make a study's MLflow pages answer the question without a click.

    * cell runs logged before they were top-level lose their ``mlflow.parentRunId`` and get
      their ``method``/``scene``/``seed`` tags;
    * the study run's description (its overview) is the study's markdown tables
      (its ``files/*.md``), the experiment's description (above its runs table) a line
      linking the cells view followed by the same tables;
    * the saved view ``cells`` (experiment tag ``mlflow.sharedViewState.cells``) lists the
      finished cell runs by name with their method, scene, seed and main metrics
      (:func:`main_metrics`) as columns.

    Returns
    -------
    dict
        ``{"view_columns": [...], "metrics": [...], "tables": [...]}``.
    """
    client = _client(resolve_uri(tracking_uri))
    cells = _all_runs(client, experiment_id, f"tags.`lfd.role` = 'cell' and tags.`lfd.study` = '{study}'")
    for r in cells:
        if r.data.tags.get("mlflow.parentRunId"):
            client.delete_tag(r.info.run_id, "mlflow.parentRunId")
        if "method" not in r.data.tags:
            for k, v in cell_tags(r.data.tags.get("lfd.cell", r.info.run_name), r.data.params).items():
                client.set_tag(r.info.run_id, k, v)
    study_run = client.get_run(study_run_id)
    if study_run.info.run_name != _study_run_name(study):  # named "<study> (all cells)" while it nested them
        client.set_tag(study_run_id, "mlflow.runName", _study_run_name(study))
    metrics = main_metrics({k for r in cells for k in r.data.metrics}, study_run.data.metrics)
    md, tables = _study_markdown(client, study_run_id)
    if md:
        client.set_tag(study_run_id, _NOTE, _clip(md, _RUN_NOTE_MAX, f"(cut here: the whole table is {', '.join(tables)} in this run's files)"))
    head = (f"**{study}**: the study's table (expand); every cell with its method, scene, seed and metrics: "
            f"view [{CELLS_VIEW}]({study_page_url(experiment_id)}) (menu Views)")
    client.set_experiment_tag(experiment_id, _NOTE, _clip(head + ("\n\n" + md if md else ""), _EXP_NOTE_MAX,
                                                         f"(cut here: see the run {_study_run_name(study)})"))
    columns = ["tags.`method`", "tags.`scene`", "tags.`seed`", *(f"metrics.`{m}`" for m in metrics)]
    state = {"searchFilter": "tags.`lfd.role` = 'cell'", "orderByKey": "tags.`mlflow.runName`", "orderByAsc": True,
             "selectedColumns": columns, "columnOrder": columns,
             "columnWidths": {c: 130 for c in columns if c.startswith("metrics.")}}
    now = int(time.time() * 1000)
    old = client.get_experiment(experiment_id).tags.get(_VIEW_TAG + CELLS_VIEW)
    try:
        created = int(json.loads(old)["createdAt"]) if old else now
    except (ValueError, KeyError, TypeError):  # edited by hand: saved anew
        created = now
    client.set_experiment_tag(experiment_id, _VIEW_TAG + CELLS_VIEW, json.dumps(
        {"name": CELLS_VIEW, "createdAt": created, "updatedAt": now,
         "state": json.dumps(state)}))
    log.info("MLflow page of %s: %d cells, view columns %s", study, len(cells), ", ".join(columns))
    return {"view_columns": columns, "metrics": metrics, "tables": tables}
