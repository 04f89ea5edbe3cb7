"""Stages of the deformable-object tasks (paper 001).

``synth``      (task x seed [x stage]): 5 scripted demonstrations + clouds + a figure,
               at the task's default size (rope 130 cm, towel 68 x 42 cm).
``warp``       (task x scene x seed, every stage): render the test scene, register
               every demo's cloud to it with TPS-RPM, warp and DTW-align the demos.
``execute``    (study x scene x method variant x seed): fit the gains (ours), build
               the controller plan of the method, run it in the test scene, record
               the task metrics (MLflow run per cell).
``aggregate``  (study, :mod:`lfd.stages.deformable_report`): mean +- sd over seeds, the
               paper's numbers beside ours, the claims table, Fig. 2 / Fig. 5 look-alikes.

A test scene is ``task.params`` overridden by ``scene`` (e.g. ``scene=length_m=1.6``);
its scene seed is :func:`lfd.experiments.deformable.scene_seed` of ``seed``, the
demos are those synthesised with ``seed`` at the default size.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from .. import tracking
from ..config import LfdConfig, cell_identity, config_hash, flatten
from ..data import atomic_write_text, load_arrays, save_arrays
from ..paths import parse_scene, scene_label
from ..provenance import check_made_by
from ..sim.errors import SimulationDiverged
from ..tasks import task_names

log = logging.getLogger(__name__)

__all__ = ["synth_deformable", "warp_stage", "execute_stage", "stage_demo_dir", "demo_files"]


def _stages(task: str) -> tuple[str, ...]:
    from lfd.tasks import get_task

    return get_task(task).stages


def stage_demo_dir(demos_dir: str | Path, stage: str) -> Path:
    """Directory of one stage's demos: ``<demos_dir>/<stage>``."""
    return Path(demos_dir) / stage


def demo_files(demos_dir: str | Path, stage: str, n_demos: int) -> list[Path]:
    """``demo_0.npz`` .. ``demo_{n-1}.npz`` of one stage."""
    return [stage_demo_dir(demos_dir, stage) / f"demo_{k}.npz" for k in range(n_demos)]


def _task_params(cfg: DictConfig, scene: dict | None = None) -> dict:
    params = OmegaConf.to_container(cfg.task.params, resolve=True)
    params.update(scene or {})
    return params


def _settings(cfg: DictConfig):
    from lfd.settings import LearnerSettings

    return LearnerSettings.from_dict(OmegaConf.to_container(cfg.method.params, resolve=True))


def _registration(cfg: DictConfig) -> dict:
    reg = (OmegaConf.to_container(cfg.study.params, resolve=True) or {}).get("registration") or {}
    return dict(reg)


# ---------------------------------------------------------------------- synth
def synth_deformable(cfg: DictConfig, c: LfdConfig) -> list[Path]:
    """Record ``task.n_demos`` demos of one stage (``task.stage``, default: the first)."""
    from ..plots.deformable import plot_demos
    from ..sim.deformable import synthesize

    params = OmegaConf.to_container(cfg.task.params, resolve=True)
    stage = c.task.stage or _stages(c.task.name)[0]
    out_dir = stage_demo_dir(cfg.paths.demos_dir, stage)
    log.info(
        "synthesising %d %s demonstrations (seed %d, stage %s) into %s",
        c.task.n_demos,
        c.task.name,
        c.seed,
        stage,
        out_dir,
    )
    paths = synthesize(c.task.name, params, c.seed, c.task.n_demos, out_dir, stage=stage)
    fig = plot_demos(paths, out_dir / "demos.png")
    log.info("wrote %d demos and %s", len(paths), fig)
    return paths


# ----------------------------------------------------------------------- warp
def warp_stage(cfg: DictConfig, c: LfdConfig) -> list[Path]:
    """Warp the demos of ``task.stage`` (default: every stage) into the test scene (``scene``, ``seed``)."""
    from ..experiments.deformable import warp_to_scene
    from ..sim.deformable import load_task_demo, scene_cloud
    from ..tasks import scene_seed

    task = c.task.name
    if task not in task_names():
        raise ValueError(f"warp needs a deformable task ({', '.join(task_names())}), got task={task}")
    scene = parse_scene(c.scene)
    params = _task_params(cfg, scene)
    ss = scene_seed(c.seed)
    out_dir = Path(cfg.paths.warped_dir)
    voxel = c.study.voxel_m
    outs = []
    for stage in [c.task.stage] if c.task.stage else _stages(task):
        files = demo_files(cfg.paths.demos_dir, stage, c.task.n_demos)
        missing = [str(f) for f in files if not f.exists()]
        if missing:
            raise FileNotFoundError(
                f"demo file(s) {missing} missing: run `python -m lfd synth task={task} "
                f"task.stage={stage} seed={c.seed}` first"
            )
        demos = [load_task_demo(f, task) for f in files]
        made_with = {
            "task": task,
            "stage": stage,
            "seed": c.seed,
            "params": OmegaConf.to_container(cfg.task.params, resolve=True),
        }
        remake = f"python -m lfd synth task={task} task.stage={stage} seed={c.seed} budget={c.budget.name}"
        for f, d in zip(files, demos):
            check_made_by(f, {k: d.meta.get(k) for k in made_with}, made_with, remake)
        cloud = scene_cloud(task, params, ss, stage=stage)
        log.info(
            "%s/%s scene %s seed %d: registering %d demos to a %d-point test cloud",
            task,
            stage,
            scene_label(scene),
            c.seed,
            len(demos),
            len(cloud),
        )
        w = warp_to_scene(demos, cloud, registration=_registration(cfg), voxel_m=voxel)
        path = out_dir / f"{stage}.npz"
        save_arrays(
            path,
            w.to_arrays(),
            {
                "task": task,
                "stage": stage,
                "scene": scene,
                "seed": c.seed,
                "scene_seed": ss,
                "demos": [str(f) for f in files],
                "costs": w.warped.costs.tolist(),
                "order": w.warped.order.tolist(),
            },
        )
        log.info(
            "wrote %s (registration costs %s, reference demo %d)",
            path,
            np.round(w.warped.costs, 8).tolist(),
            int(w.warped.order[0]),
        )
        outs.append(path)
    return outs


# -------------------------------------------------------------------- execute
def _save_before_after(images: dict, png, title: str) -> None:
    """The scene's rendering before and after the episode, side by side (the first seed's cells)."""
    from lfd.plots.sculpt import save_figure

    from ..plots.deformable import plot_before_after

    save_figure(plot_before_after(images["before"], images["after"], title=title), png)


def execute_stage(cfg: DictConfig, c: LfdConfig) -> Path:
    """Execute one method in one test scene (every stage of the study) and log the metrics."""
    from ..experiments.deformable import WarpResult, controller_plan, teacher_test_plan
    from ..sim.deformable import run_episode
    from ..tasks import scene_seed

    task = c.study.task or c.task.name
    if task != c.task.name:
        raise ValueError(
            f"study={c.study.name} is a {c.study.task} study but task={c.task.name}; use task={c.study.task}"
        )
    settings = _settings(cfg)
    scene = parse_scene(c.scene)
    params = _task_params(cfg, scene)
    ss = scene_seed(c.seed)
    cell = Path(cfg.paths.scene_cell_dir)
    stages = list(c.study.stages or _stages(task))
    label = cell.name  # the cell's directory name (lfd.paths.cell_dir): scene, method variant, seed
    info = tracking.read_init(cfg.paths.tracking_init, c.study.name) if c.tracking.enabled else {}
    h = config_hash(cfg)
    if c.share_from:
        return _copy_cell(cfg, c, Path(c.share_from), cell, label, h, info)
    with tracking.cell_run(
        c.tracking, c.study.experiment, c.study.name, label, flatten(cfg), h, parent_run_id=info.get("parent_run_id")
    ) as ml:
        rows, arrays = [], {}
        for i, stage in enumerate(stages):
            wpath = Path(cfg.paths.warped_dir) / f"{stage}.npz"
            if not wpath.exists():
                raise FileNotFoundError(
                    f"{wpath} is missing: run `python -m lfd warp task={task} "
                    f"scene='{scene_label(scene)}' seed={c.seed}` first"
                )
            a, _ = load_arrays(wpath, required=("t_s", "q_m", "u_N", "grip", "stage"))
            warp = WarpResult.from_arrays(a)
            if c.method.name == "teacher":  # the ceiling row: the privileged teacher on the test scene
                plan, imp = teacher_test_plan(task, params, ss, stage), None
            else:
                plan, imp = controller_plan(warp, c.method.name, settings)
            row = {"stage": stage, "status": "ok", "message": ""}
            try:
                res = run_episode(task, params, ss, plan, stage=stage, return_images=c.seed == c.study.seeds[0])
            except SimulationDiverged as exc:
                # a world that blows up is a bug in the world, never a table entry (slips and stalls,
                # the physical outcomes of too much force, are recorded in the metrics)
                raise SimulationDiverged(
                    f"{task}/{stage} cell {label}: {exc} -- the simulation, not the method, "
                    "failed; fix the world (lfd/sim) before tabulating this study"
                ) from exc
            row.update({k: float(v) for k, v in res.items() if np.isscalar(v)})
            if "images" in res:
                _save_before_after(res["images"], cell / f"{stage}_before_after.png", f"{task}/{stage} {label}")
            rows.append(row)
            T = plan.t_s.size
            kp = np.einsum("tii->ti", imp.Kp) if imp is not None else np.einsum("tnii->tni", plan.Kp).reshape(T, -1)
            kv = np.einsum("tii->ti", imp.Kv) if imp is not None else np.einsum("tnii->tni", plan.Kv).reshape(T, -1)
            arrays.update(
                {
                    f"{stage}.t_s": imp.t if imp is not None else plan.t_s,
                    f"{stage}.Kp": kp,
                    f"{stage}.Kv": kv,
                    f"{stage}.stage": plan.stage,
                    f"{stage}.plan_Kp": np.einsum("tnii->tni", plan.Kp),
                    f"{stage}.pos_m": plan.pos_m,
                    f"{stage}.force_N": plan.force_N,
                }
            )
            if ml is not None:
                ml.log_metric("stages_done", i + 1, step=i + 1)
        df = pd.DataFrame(rows)
        atomic_write_text(cell / "results.csv", df.to_csv(index=False, float_format="%.8g"))
        save_arrays(
            cell / "plan.npz",
            arrays,
            {"method": c.method.variant, "scene": scene, "seed": c.seed, "settings": settings.to_dict()},
        )
        metrics = {}
        for r in rows:
            for k, v in r.items():
                if isinstance(v, float) and np.isfinite(v):
                    metrics[f"{r['stage']}.{k}"] = v
            metrics[f"{r['stage']}.diverged"] = float(r["status"] != "ok")
        _record_cell(
            ml,
            cell,
            {
                "metrics": metrics,
                "config_hash": h,
                "cell_identity": cell_identity(cfg),
                "status": [r["status"] for r in rows],
            },
        )
    log.info("%s:\n%s", label, df.drop(columns=["message"]).to_string())
    return cell / "metrics.json"


def _record_cell(ml, cell: Path, record: dict) -> None:
    """Log a cell's metrics and results.csv to its MLflow run (``ml``, or None untracked) and write
    ``record`` (its ``metrics``, ``config_hash``, ``cell_identity``, ...) as ``cell/metrics.json``."""
    if ml is not None:
        ml.log_metrics({tracking.metric_key(k): v for k, v in record["metrics"].items()})
        ml.log_artifact(str(cell / "results.csv"), artifact_path="files")
    atomic_write_text(cell / "metrics.json", json.dumps(record, indent=2, sort_keys=True))


def _copy_cell(cfg: DictConfig, c: LfdConfig, src: Path, cell: Path, label: str, h: str, info: dict) -> Path:
    """The cell as computed once in ``src`` for several studies: its files copied into ``cell``
    after checking that the same config made them (:func:`lfd.config.cell_identity`), and an MLflow
    run in this study's experiment with the same metrics, tagged ``lfd.computed_in``."""
    import shutil

    from ..data import atomic_path

    meta_path = src / "metrics.json"
    if not meta_path.exists():
        raise FileNotFoundError(
            f"share_from={src}: {meta_path} is missing; the shared cell must be computed first "
            f"(Snakemake's execute_shared_{c.task.name} job does)"
        )
    meta = json.loads(meta_path.read_text())
    want = cell_identity(cfg)
    if meta.get("cell_identity") != want:
        raise ValueError(
            f"share_from={src} holds a cell of another configuration (identity "
            f"{meta.get('cell_identity')}, this cell's {want}); it was not copied. Remake it, or run "
            f"this cell on its own (without share_from)"
        )
    files = sorted(f for f in src.iterdir() if f.is_file() and not f.name.startswith(".") and f.name != "metrics.json")
    for f in files:
        with atomic_path(cell / f.name) as tmp:
            shutil.copyfile(f, tmp)
    with tracking.cell_run(
        c.tracking, c.study.experiment, c.study.name, label, flatten(cfg), h, parent_run_id=info.get("parent_run_id")
    ) as ml:
        if ml is not None:
            ml.set_tag("lfd.computed_in", str(src))
        _record_cell(ml, cell, {**meta, "config_hash": h, "computed_in": str(src)})
    log.info("%s: copied from %s (the same cell, computed once for every study that has it)", label, src)
    return cell / "metrics.json"
