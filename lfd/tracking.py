"""MLflow conventions, in one place.

* Store: ``tracking.tracking_uri`` (default ``sqlite:///results/mlflow.db``),
  artifacts under ``tracking.artifact_dir`` (set when an experiment is
  created). ``MLFLOW_TRACKING_URI`` in the environment wins, so cluster jobs
  can point at one ``mlflow server``.
* One MLflow experiment per study, one run per cell and one study run per study.
  :func:`init_store` (the upstream ``init-tracking`` job) creates them all, so that
  parallel first writers never race on the sqlite schema migration or on the ids, and
  leaves each study without cell runs in MLflow's *deleted* stage: the experiments
  list shows only the studies that ran. A study's first :func:`cell_run` restores its
  experiment (and its study run). The study run (``lfd.role = parent``) holds the
  study's summary metrics and tables; the cell runs are top-level runs beside it (tag
  ``lfd.study_run_id``), not nested under it: MLflow's runs table hides nested runs
  behind a collapsed parent.
* A cell run is tagged ``lfd.study``, ``lfd.cell``, ``lfd.config_hash``,
  ``lfd.git_rev`` and, for the runs table, ``method``, ``scene`` and ``seed``; its
  description names the cell, the units of its metrics and its figures, and every
  figure (``*.png``) its stage wrote to the cell's directory is logged under
  ``figures/``. Rerunning a cell deletes its previous run for good first
  (:func:`purge_run`), so MLflow holds exactly one run per cell, like the files on disk.
* Tables are logged with ``mlflow.log_table`` under a fixed name *after* the
  previous run is gone, so a rerun replaces instead of appending.
* What a person sees (:func:`publish_study_page`, run when a study's aggregate
  closes its study run): the experiment's description starts with one plain-text
  line (what the experiments list shows), then links to the saved view ``cells``
  (:func:`study_page_url`: every cell with its method, scene, seed and main metrics as
  columns) and to the study's table rendered on the study run's page
  (:func:`study_table_url`), the metrics' units, and the tables themselves; the study
  run's description is the study's tables. MLflow 3 cannot set an experiment's default
  columns, hence the saved view and its link. Its UI opens in the GenAI mode unless the
  URL (or the toggle, remembered by the browser) asks for ``workflowType=machine_learning``
  (:data:`UI_MODE`, :func:`ui_url`).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any, Iterator

from .jobcontrol import deferred_stop

log = logging.getLogger(__name__)

__all__ = [
    "init_store",
    "cell_run",
    "study_parent_run",
    "publish_study_page",
    "study_page_url",
    "study_table_url",
    "ui_url",
    "main_metrics",
    "metric_key",
    "metric_unit",
    "units_note",
    "purge_run",
    "git_revision",
    "resolve_uri",
    "CELLS_VIEW",
    "UI_MODE",
]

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
        path = Path(uri[len("sqlite:///") :]).resolve()
        path.parent.mkdir(parents=True, exist_ok=True)
        return f"sqlite:///{path}"
    return uri


def git_revision(default: str = "unknown") -> str:
    """The git revision of the working tree (``+dirty`` if modified)."""
    try:
        root = Path(__file__).resolve().parents[1]
        rev = subprocess.run(
            ["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10
        )
        if rev.returncode != 0:
            return default
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
        )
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


def _experiment_id(client, name: str, artifact_dir: str, restore: bool = True) -> str:
    """Id of the experiment ``name``, created if missing and (with ``restore``) made active.

    Parallel first cells of a study may restore its experiment at the same time: the one
    that finds it active already carries on.
    """
    from mlflow.exceptions import MlflowException

    exp = client.get_experiment_by_name(name)
    if exp is not None:
        if restore and exp.lifecycle_stage == "deleted":
            try:
                client.restore_experiment(exp.experiment_id)
            except MlflowException:
                if client.get_experiment(exp.experiment_id).lifecycle_stage != "active":
                    raise
        return exp.experiment_id
    art = Path(artifact_dir).resolve() / name
    art.mkdir(parents=True, exist_ok=True)
    return client.create_experiment(name, artifact_location=art.as_uri())


def init_store(tracking_uri: str, artifact_dir: str, experiments: dict[str, str]) -> dict[str, dict[str, str]]:
    """Create the store, one experiment per study and one study run per study.

    A study with no cell run yet is left in MLflow's deleted stage (its ids stay valid):
    the experiments list shows only studies that ran, and the study's first
    :func:`cell_run` restores it. Calling it again keeps the ids.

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
    from mlflow.entities import ViewType

    uri = resolve_uri(tracking_uri)
    client = _client(uri)
    out = {}
    for study, exp_name in sorted(experiments.items()):
        exp_id = _experiment_id(client, exp_name, artifact_dir, restore=False)
        runs = client.search_runs(
            [exp_id],
            filter_string=f"tags.`lfd.role` = 'parent' and tags.`lfd.study` = '{study}'",
            run_view_type=ViewType.ALL,
            max_results=1,
        )
        name = _study_run_name(study)
        if runs:
            parent = runs[0].info.run_id
            if runs[0].info.run_name != name:  # a store from before the cells were un-nested
                client.set_tag(parent, "mlflow.runName", name)
        else:
            if client.get_experiment(exp_id).lifecycle_stage == "deleted":
                client.restore_experiment(exp_id)
            with deferred_stop():  # a stop signal waits: the study run is never left RUNNING
                run = client.create_run(exp_id, run_name=name, tags={"lfd.role": "parent", "lfd.study": study})
                parent = run.info.run_id
                client.set_terminated(parent, "FINISHED")
        exp = client.get_experiment(exp_id)
        if not exp.tags.get(_NOTE):
            client.set_experiment_tag(
                exp_id,
                _NOTE,
                f"{study}: every cell of the study is a run below; its table "
                "appears here when the study's aggregate job has run.",
            )
        ran = client.search_runs(
            [exp_id], filter_string="tags.`lfd.role` = 'cell'", run_view_type=ViewType.ALL, max_results=1
        )
        if not ran and client.get_experiment(exp_id).lifecycle_stage == "active":
            client.delete_experiment(exp_id)  # hidden until its first cell run
        out[study] = {"experiment": exp_name, "experiment_id": exp_id, "parent_run_id": parent}
    return out


def purge_run(client, run_id: str) -> None:
    """Delete a run for good: its artifacts, then its rows in the store.

    The run is first marked deleted (``MlflowClient.delete_run``, so readers stop
    listing it), its artifact directory is removed through its artifact repository
    (``delete_artifacts``, as ``mlflow gc`` does; the emptied ``<run id>/`` folder of a
    local store goes too), and a store that can hard-delete (sqlite and the other
    SQLAlchemy stores) drops its metadata, metrics, params and tags with
    ``_hard_delete_run``, the call ``mlflow gc`` makes. A REST store (``mlflow server``)
    has no such call: there the run stays in the deleted stage until ``mlflow gc`` runs on
    the server.
    """
    from mlflow.store.artifact.artifact_repository_registry import get_artifact_repository

    run = client.get_run(run_id)
    if run.info.lifecycle_stage != "deleted":
        client.delete_run(run_id)
    try:
        get_artifact_repository(run.info.artifact_uri).delete_artifacts()
    except Exception:  # an artifact store that cannot delete: the run's rows still go
        log.warning("could not delete the artifacts of run %s (%s)", run_id, run.info.artifact_uri, exc_info=True)
    uri = run.info.artifact_uri or ""
    if uri.startswith("file:"):
        from mlflow.utils.file_utils import local_file_uri_to_path

        folder = Path(local_file_uri_to_path(uri))
        folder = folder.parent if folder.name == "artifacts" else folder
        if folder.name == run_id and folder.is_dir():
            shutil.rmtree(folder, ignore_errors=True)  # the run's own folder, emptied above
    store = client._tracking_client.store
    if hasattr(store, "_hard_delete_run"):
        store._hard_delete_run(run_id)
    else:
        log.info("run %s is deleted; this store cannot purge it: run `mlflow gc` on the server", run_id)


def _delete_previous(client, exp_id: str, study: str, cell: str) -> int:
    from mlflow.entities import ViewType

    runs = client.search_runs(
        [exp_id],
        filter_string=f"tags.`lfd.study` = '{study}' and tags.`lfd.cell` = '{cell}'",
        run_view_type=ViewType.ALL,
        max_results=1000,
    )
    for r in runs:
        purge_run(client, r.info.run_id)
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
    """Open the MLflow run of one cell (replacing any earlier run of it for good).

    Yields the ``mlflow`` module (or ``None`` when tracking is disabled) with
    the run active; the run ends FINISHED on success, FAILED on error and KILLED when the
    process is stopped (SIGINT, SIGTERM, SIGHUP: :mod:`lfd.jobcontrol`). On
    success, before it ends, every ``*.png`` in the cell's directory (the ``paths.*``
    param named like the cell) that the body did not log is logged under ``figures/``,
    and the run's description names the cell, its metrics' units (:func:`units_note`)
    and its figures.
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
        log.info("deleted %d earlier MLflow run(s) of cell %s for good", n, cell)
    ctags = cell_tags(cell, params)
    tags = {
        "lfd.study": study,
        "lfd.cell": cell,
        "lfd.config_hash": config_hash,
        "lfd.git_rev": tracking.git_rev or git_revision(),
        "lfd.role": "cell",
        **ctags,
    }
    if parent_run_id:
        tags["lfd.study_run_id"] = parent_run_id
    mlflow.set_experiment(experiment_id=exp_id)
    # a top-level run, not nested under the study run: the runs table would hide it behind its parent
    with _open_run(cell, run_name=cell, tags=tags) as run:
        items = [(k, v) for k, v in params.items()]
        for i in range(0, len(items), 100):
            mlflow.log_params({k: _param_str(v) for k, v in items[i : i + 100]})
        yield mlflow
        figures = _log_cell_figures(client, run.info.run_id, _cell_dir(params, cell))
        if not figures:
            log.warning("the MLflow run of cell %s carries no figure (none logged, no *.png in its directory)", cell)
        metrics = client.get_run(run.info.run_id).data.metrics
        mlflow.set_tag(_NOTE, _cell_note(study, cell, ctags, metrics, figures))
    log.info("MLflow run %s (%s) logged to %s", run.info.run_id, cell, uri)


@contextlib.contextmanager
def _open_run(what: str, **start_run) -> Iterator[Any]:
    """``mlflow.start_run(**start_run)`` whose run ends FINISHED, FAILED on an error, or KILLED
    when the process is stopped (``KeyboardInterrupt``, which :class:`lfd.jobcontrol.Stopped`
    is). A stop signal waits while the run opens or ends (:func:`lfd.jobcontrol.deferred_stop`),
    so none is left RUNNING."""
    import mlflow

    run, status = None, "FAILED"
    try:
        with deferred_stop():
            run = mlflow.start_run(**start_run)
        yield run
        status = "FINISHED"
    except KeyboardInterrupt:
        status = "KILLED"
        log.warning("MLflow run of %s ends KILLED: the process was stopped", what)
        raise
    finally:
        if run is not None:
            with deferred_stop():
                mlflow.end_run(status)


def _cell_dir(params: dict[str, Any], cell: str) -> Path | None:
    """The cell's directory: the ``paths.*`` param whose last part is the cell's name."""
    for k, v in params.items():
        if k.startswith("paths.") and isinstance(v, (str, os.PathLike)) and Path(v).name == cell and Path(v).is_dir():
            return Path(v)
    return None


def _artifact_files(client, run_id: str, path: str | None = None) -> list[str]:
    out = []
    for f in client.list_artifacts(run_id, path):
        out += _artifact_files(client, run_id, f.path) if f.is_dir else [f.path]
    return out


def _log_cell_figures(client, run_id: str, cell_dir: Path | None) -> list[str]:
    """Log the cell directory's figures the run lacks (by file name); all its figure paths."""
    logged = _artifact_files(client, run_id)
    names = {Path(f).name for f in logged}
    for png in sorted(cell_dir.glob("*.png")) if cell_dir is not None else []:
        if png.name not in names:
            client.log_artifact(run_id, str(png), artifact_path="figures")
            logged.append(f"figures/{png.name}")
    return sorted(f for f in logged if f.endswith((".png", ".jpg", ".svg")))


def _cell_note(study: str, cell: str, tags: dict[str, str], metrics: dict[str, float], figures: list[str]) -> str:
    lines = [
        f"Cell {cell} of the study {study}: method {tags.get('method') or '-'}, scene {tags.get('scene')}, "
        f"seed {tags.get('seed')}. Its figures and files are in the Artifacts tab.",
        "",
    ]
    if figures:
        lines += ["Figures: " + ", ".join(f"`{f}`" for f in figures) + ".", ""]
    units = units_note(metrics)
    if units:
        lines += [units]
    return _clip("\n".join(lines).strip() + "\n", _RUN_NOTE_MAX, "(cut here)")


#: a character MLflow refuses in a metric key (it takes letters, digits, ``_ - . / `` and spaces)
_UNSAFE_KEY = re.compile(r"[^0-9A-Za-z_\-. /]")


def metric_key(name: str, *parts: Any, **scales: float) -> str:
    """The MLflow metric key of ``name`` with its suffixes: ``name``, each of ``parts`` (a scene,
    a method, a medium) and each of ``scales`` (``sn=0.8`` -> ``sn0.8``, the number as ``:g``
    writes it) joined by ``.``; every character MLflow refuses in a key becomes ``_``.

    A key that is already safe is returned as it is, so ``metric_key(metric_key(k)) == metric_key(k)``.

    >>> metric_key("E_n_mean", "GWDL-3", sn=0.8, sp=1.0)
    'E_n_mean.GWDL-3.sn0.8.sp1'
    >>> metric_key("tighten.loop_diameter_m", "length_m=1.6", "method=ours,sigma=0.1")
    'tighten.loop_diameter_m.length_m_1.6.method_ours_sigma_0.1'
    >>> metric_key("claims_held", "coupled_clay")
    'claims_held.coupled_clay'
    """
    key = ".".join([str(name), *map(str, parts), *(f"{k}{v:g}" for k, v in scales.items())])
    return _UNSAFE_KEY.sub("_", key)


#: (pattern of a metric key, unit, what it is); the first match wins
_UNITS = [
    (r"(^|\.)E_[np](_|$)", "m^2", "total square tracking error over the plan"),
    (r"(^|\.)dev_[np](_|$)", "1", "largest deviation from the plan, a fraction of the plan's range"),
    (r"(^|[._])mse_", "N^2", "mean square force estimation error"),
    (r"fraction", "1", "a fraction"),
    (r"(^|[._])n_|_done$|plans_done|stages_done|claims_held", "count", ""),
    (r"_m_s$", "m/s", ""),
    (r"_rad$", "rad", ""),
    (r"_deg$", "deg", ""),
    (r"_mm$", "mm", ""),
    (r"_m$", "m", ""),
    (r"_N$", "N", ""),
    (r"_s$", "s", ""),
    (r"diverged", "0/1", "1 if the simulation diverged"),
]


def metric_unit(key: str) -> tuple[str, str] | None:
    """The unit of a metric key of this project and what the metric is, or ``None`` if unknown.

    >>> metric_unit("E_n_sn0.8_sp1")
    ('m^2', 'total square tracking error over the plan')
    >>> metric_unit("tighten.loop_diameter_m")
    ('m', '')
    >>> metric_unit("tighten.tension_N")[0], metric_unit("mse_normal_Demo1")[0], metric_unit("erase.erased_fraction")[0]
    ('N', 'N^2', '1')
    """
    for pat, unit, what in _UNITS:
        if re.search(pat, key):
            return unit, what
    return None


def units_note(keys) -> str:
    """One markdown paragraph: the units of the metrics ``keys`` (grouped by unit) and how the values read.

    >>> units_note(["E_n", "E_p", "dev_n"]).split("; ")[0]
    'Units (SI): E_n, E_p in m^2 (total square tracking error over the plan)'
    """
    groups: dict[tuple[str, str], list[str]] = {}
    for k in sorted(keys):
        u = metric_unit(k)
        if u is not None:
            groups.setdefault(u, []).append(k)
    if not groups:
        return ""
    parts = []
    for (unit, what), ks in groups.items():
        shown = ", ".join(ks[:6]) + (f" and {len(ks) - 6} more" if len(ks) > 6 else "")
        parts.append(
            f"{shown} " + ("dimensionless" if unit in ("1", "0/1") else f"in {unit}") + (f" ({what})" if what else "")
        )
    example = next((u for (u, _w) in groups if u not in ("1", "0/1", "count")), None)
    tail = f" Values are logged at full precision: read 0.000123456 {example} as 1.23e-4 {example}." if example else ""
    return "Units (SI): " + "; ".join(parts) + "." + tail


@contextlib.contextmanager
def study_parent_run(tracking: Any, init_file: str | os.PathLike, study: str) -> Iterator[Any]:
    """Reopen the study run of ``study`` (from the init file) to log summaries; then publish its page."""
    if not tracking.enabled:
        yield None
        return
    import mlflow

    info = read_init(init_file, study)
    uri = resolve_uri(tracking.tracking_uri)
    exp_id = _experiment_id(_client(uri), info["experiment"], tracking.artifact_dir)  # active, as its cells made it
    with _open_run(f"study run of {study}", run_id=info["parent_run_id"]):
        yield mlflow
    try:
        publish_study_page(uri, info["experiment_id"] or exp_id, study, info["parent_run_id"])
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
    return {
        "method": variant[len("method=") :] if variant.startswith("method=") else variant,
        "scene": scene,
        "seed": seed,
    }


#: cell metrics that describe how a run went rather than its result (not columns of the cells view)
_NOT_MAIN = re.compile(
    r"(^|[._])(initial|train|dev)_|diverged|_done$|steps_per_s$|wall_s$|slip_time_s$|stall_fraction$"
)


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

    >>> main_metrics(
    ...     ["E_n", "E_p", "dev_n", "train_mse_normal_Demo1"], ["E_n_mean.LR.sn0.8.sp1", "E_p_mean.LR.sn0.8.sp1"]
    ... )
    ['E_n', 'E_p']
    >>> main_metrics(["tighten.tension_N", "tighten.initial_tension_N", "tighten.wall_s"])
    ['tighten.tension_N']
    """
    cell_keys, study_keys = sorted(set(cell_keys)), list(study_keys)
    summarised = [k for k in cell_keys if any(s.startswith((k + ".", k + "_mean")) for s in study_keys)]
    return (summarised or [k for k in cell_keys if not _NOT_MAIN.search(k)])[:limit]


def ui_url(base: str = "") -> str:
    """URL of the experiments list in MLflow 3's model-training view (not its GenAI home page)."""
    return f"{base}/#/experiments?{UI_MODE}"


def study_page_url(experiment_id: str, base: str = "") -> str:
    """URL of a study's cells view (``base`` is the server, e.g. ``http://127.0.0.1:5000``)."""
    return f"{base}/#/experiments/{experiment_id}/runs?{UI_MODE}&viewStateShareKey={CELLS_VIEW}"


def study_table_url(experiment_id: str, study_run_id: str, table: str, base: str = "") -> str:
    """URL of a study's table (``files/<table>``, markdown) rendered on its study run's Artifacts tab."""
    return f"{base}/#/experiments/{experiment_id}/runs/{study_run_id}/artifacts/files/{table}?{UI_MODE}"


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
    mds = sorted(
        (f.path for f in client.list_artifacts(run_id, "files") if f.path.endswith(".md")),
        key=lambda p: (Path(p).name.startswith("claims"), p),
    )  # the study's tables before its claims
    with tempfile.TemporaryDirectory() as tmp:
        texts = [Path(client.download_artifacts(run_id, p, tmp)).read_text() for p in mds]
    return "\n\n".join(t.strip() for t in texts), [Path(p).name for p in mds]


def publish_study_page(tracking_uri: str, experiment_id: str, study: str, study_run_id: str) -> dict[str, Any]:
    """Make a study's MLflow pages answer the question without a click.

    * cell runs logged before they were top-level lose their ``mlflow.parentRunId`` and get
      their ``method``/``scene``/``seed`` tags;
    * the study run's description (its overview) is the study's markdown tables
      (its ``files/*.md``); the experiment's description (:func:`study_description`) one
      plain-text line (what the experiments list and the collapsed header show), the links
      to the cells view and to the study's table rendered on the study run's page, the
      metrics' units and the tables;
    * the saved view ``cells`` (experiment tag ``mlflow.sharedViewState.cells``) lists the
      finished cell runs by name with their method, scene, seed and main metrics
      (:func:`main_metrics`) as columns.

    Returns
    -------
    dict
        ``{"view_columns": [...], "metrics": [...], "tables": [...], "description": str}``.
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
        client.set_tag(
            study_run_id,
            _NOTE,
            _clip(md, _RUN_NOTE_MAX, f"(cut here: the whole table is {', '.join(tables)} in this run's files)"),
        )
    note = study_description(study, experiment_id, study_run_id, len(cells), metrics, md, tables)
    client.set_experiment_tag(experiment_id, _NOTE, note)
    columns = ["tags.`method`", "tags.`scene`", "tags.`seed`", *(f"metrics.`{m}`" for m in metrics)]
    state = {
        "searchFilter": "tags.`lfd.role` = 'cell'",
        "orderByKey": "tags.`mlflow.runName`",
        "orderByAsc": True,
        "selectedColumns": columns,
        "columnOrder": columns,
        "columnWidths": {c: 130 for c in columns if c.startswith("metrics.")},
    }
    now = int(time.time() * 1000)
    old = client.get_experiment(experiment_id).tags.get(_VIEW_TAG + CELLS_VIEW)
    try:
        created = int(json.loads(old)["createdAt"]) if old else now
    except (ValueError, KeyError, TypeError):  # edited by hand: saved anew
        created = now
    client.set_experiment_tag(
        experiment_id,
        _VIEW_TAG + CELLS_VIEW,
        json.dumps({"name": CELLS_VIEW, "createdAt": created, "updatedAt": now, "state": json.dumps(state)}),
    )
    log.info("MLflow page of %s: %d cells, view columns %s", study, len(cells), ", ".join(columns))
    return {"view_columns": columns, "metrics": metrics, "tables": tables, "description": note}


def _plain(text: str) -> str:
    """``text`` without markdown markup characters (the experiments list shows a description raw)."""
    return re.sub(r"\s+", " ", re.sub(r"[*`#\[\]|<>]", "", text)).strip()


def study_description(
    study: str,
    experiment_id: str,
    study_run_id: str,
    n_cells: int,
    metrics: list[str],
    md: str = "",
    tables: list[str] = (),
) -> str:
    """The experiment description of a study (markdown whose first paragraph is plain text).

    The first paragraph is what the experiments list shows (raw) and what the runs page shows
    before "expand": which study, how many cells, which metrics with their units, and where the
    table is. Then the links (the cells view, :func:`study_page_url`; the table,
    :func:`study_table_url`), the units (:func:`units_note`) and the tables ``md``.

    >>> md = "# 000 Table II: s\\n\\n| a |\\n|---|\\n| 1 |"
    >>> first = study_description("s", "1", "abc", 2, ["E_n"], md, ["table2.md"]).splitlines()[0]
    >>> for part in first.split("; "):
    ...     print(part)
    000 Table II: s. 2 cells, one run each
    the view cells lists them with method, scene, seed and E_n (m^2) as columns
    the study table is on the run s: study table (Artifacts, files/table2.md).
    """
    heading = next((ln.lstrip("#").strip() for ln in md.splitlines() if ln.startswith("# ")), "") or study
    shown = ", ".join(f"{m} ({metric_unit(m)[0]})" if metric_unit(m) else m for m in metrics[:4])
    shown += f" and {len(metrics) - 4} more metrics" if len(metrics) > 4 else ""
    first = (
        f"{heading}. {n_cells} cells, one run each; the view {CELLS_VIEW} lists them with method, scene, seed"
        + (f" and {shown}" if shown else "")
        + " as columns"
        + (f"; the study table is on the run {_study_run_name(study)} (Artifacts, files/{tables[0]})" if tables else "")
        + "."
    )
    links = [f"[Cells: every cell with its metrics as columns]({study_page_url(experiment_id)})"]
    if tables:
        links.append(f"[The study table, {tables[0]}]({study_table_url(experiment_id, study_run_id, tables[0])})")
    units = units_note(metrics)
    body = "\n\n".join(x for x in (_plain(first), " · ".join(links), units, md) if x)
    return _clip(body, _EXP_NOTE_MAX, f"(cut here: see the run {_study_run_name(study)})")
