"""Stages of the deformable-object tasks (paper 001).

``synth``      (task x seed [x stage]): 5 scripted demonstrations + clouds + a figure,
               at the task's default size (rope 130 cm, towel 68 x 42 cm).
``warp``       (task x scene x seed, every stage): render the test scene, register
               every demo's cloud to it with TPS-RPM, warp and DTW-align the demos.
``execute``    (study x scene x method variant x seed): fit the gains (ours), build
               the controller plan of the method, run it in the test scene, record
               the task metrics (MLflow run per cell).
``aggregate``  (study): mean +- sd over seeds, the paper's numbers beside ours, the
               claims table, Fig. 2 / Fig. 5 look-alikes, before/after images.

A test scene is ``task.params`` overridden by ``scene`` (e.g. ``scene=length_m=1.6``);
its scene seed is :func:`lfd.experiments.deformable.scene_seed` of ``seed``, the
demos are those synthesised with ``seed`` at the default size.
"""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from .. import tracking
from ..config import CONF_DIR, LfdConfig, config_hash, flatten, parse_scene, parse_variant, scene_label
from ..data import atomic_write_text, load_arrays, load_demo, save_arrays
from ..sim.errors import SimulationDiverged

log = logging.getLogger(__name__)

__all__ = ["synth_deformable", "warp_stage", "execute_stage", "aggregate_deformable", "stage_demo_dir",
           "demo_files"]


def _stages(task: str) -> tuple[str, ...]:
    from ..sim.deformable import STAGES

    return STAGES[task]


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
    from ..experiments.deformable import LearnerSettings

    return LearnerSettings.from_dict(OmegaConf.to_container(cfg.method.params, resolve=True))


def _registration(cfg: DictConfig) -> dict:
    reg = (OmegaConf.to_container(cfg.study.params, resolve=True) or {}).get("registration") or {}
    return dict(reg)


# ---------------------------------------------------------------------- synth
def synth_deformable(cfg: DictConfig, c: LfdConfig) -> list[Path]:
    """Record ``task.n_demos`` demos of one stage (``task.stage``, default: the first)."""
    from ..sim.deformable import plot_demos, synthesize

    params = OmegaConf.to_container(cfg.task.params, resolve=True)
    stage = c.task.stage or _stages(c.task.name)[0]
    out_dir = stage_demo_dir(cfg.paths.demos_dir, stage)
    log.info("synthesising %d %s demonstrations (seed %d, stage %s) into %s", c.task.n_demos, c.task.name, c.seed,
             stage, out_dir)
    paths = synthesize(c.task.name, params, c.seed, c.task.n_demos, out_dir, stage=stage)
    fig = plot_demos(paths, out_dir / "demos.png")
    log.info("wrote %d demos and %s", len(paths), fig)
    return paths


# ----------------------------------------------------------------------- warp
def warp_stage(cfg: DictConfig, c: LfdConfig) -> list[Path]:
    """Warp the demos of ``task.stage`` (default: every stage) into the test scene (``scene``, ``seed``)."""
    from ..experiments.deformable import scene_seed, warp_to_scene
    from ..sim.deformable import scene_cloud

    task = c.task.name
    if task not in ("rope", "pipe", "towel", "whiteboard"):
        raise ValueError(f"warp needs a deformable task (rope, pipe, towel, whiteboard), got task={task}")
    scene = parse_scene(c.scene)
    params = _task_params(cfg, scene)
    ss = scene_seed(c.seed)
    out_dir = Path(cfg.paths.warped_dir)
    voxel = c.study.voxel_m
    outs = []
    for stage in ([c.task.stage] if c.task.stage else _stages(task)):
        files = demo_files(cfg.paths.demos_dir, stage, c.task.n_demos)
        missing = [str(f) for f in files if not f.exists()]
        if missing:
            raise FileNotFoundError(f"demo file(s) {missing} missing: run `python -m lfd synth task={task} "
                                    f"task.stage={stage} seed={c.seed}` first")
        demos = [load_demo(f, kind=task) for f in files]
        cloud = scene_cloud(task, params, ss, stage=stage)
        log.info("%s/%s scene %s seed %d: registering %d demos to a %d-point test cloud", task, stage,
                 scene_label(scene), c.seed, len(demos), len(cloud))
        w = warp_to_scene(demos, cloud, registration=_registration(cfg), voxel_m=voxel)
        path = out_dir / f"{stage}.npz"
        save_arrays(path, w.to_arrays(), {"task": task, "stage": stage, "scene": scene, "seed": c.seed,
                                          "scene_seed": ss, "demos": [str(f) for f in files],
                                          "costs": w.warped.costs.tolist(), "order": w.warped.order.tolist()})
        log.info("wrote %s (registration costs %s, reference demo %d)", path, np.round(w.warped.costs, 8).tolist(),
                 int(w.warped.order[0]))
        outs.append(path)
    return outs


# -------------------------------------------------------------------- execute
def execute_stage(cfg: DictConfig, c: LfdConfig) -> Path:
    """Execute one method in one test scene (every stage of the study) and log the metrics."""
    from ..experiments.deformable import WarpResult, controller_plan, scene_seed
    from ..sim.deformable import run_episode

    task = c.study.task or c.task.name
    if task != c.task.name:
        raise ValueError(f"study={c.study.name} is a {c.study.task} study but task={c.task.name}; "
                         f"use task={c.study.task}")
    settings = _settings(cfg)
    scene = parse_scene(c.scene)
    params = _task_params(cfg, scene)
    ss = scene_seed(c.seed)
    cell = Path(cfg.paths.scene_cell_dir)
    stages = list(c.study.stages or _stages(task))
    label = f"{scene_label(scene)},{c.method.variant},seed={c.seed}"
    info = tracking.read_init(cfg.paths.tracking_init, c.study.name) if c.tracking.enabled else {}
    h = config_hash(cfg)
    with tracking.cell_run(c.tracking, c.study.experiment, c.study.name, label, flatten(cfg), h,
                           parent_run_id=info.get("parent_run_id")) as ml:
        rows, arrays = [], {}
        for i, stage in enumerate(stages):
            wpath = Path(cfg.paths.warped_dir) / f"{stage}.npz"
            if not wpath.exists():
                raise FileNotFoundError(f"{wpath} is missing: run `python -m lfd warp task={task} "
                                        f"scene='{scene_label(scene)}' seed={c.seed}` first")
            a, _ = load_arrays(wpath, required=("t_s", "q_m", "u_N", "grip", "stage"))
            warp = WarpResult.from_arrays(a)
            plan, imp = controller_plan(warp, c.method.name, settings)
            row = {"stage": stage, "status": "ok", "message": ""}
            try:
                res = run_episode(task, params, ss, plan, stage=stage, return_images=c.seed == c.study.seeds[0])
                row.update({k: float(v) for k, v in res.items() if np.isscalar(v)})
                if "images" in res:
                    from ..plots.deformable import plot_before_after, save_figure

                    save_figure(plot_before_after(res["images"]["before"], res["images"]["after"],
                                                  title=f"{task}/{stage} {label}"), cell / f"{stage}_before_after.png")
            except SimulationDiverged as exc:
                # a plan that blows up the simulation (e.g. pulls the rope far beyond its
                # length with stiff gains) failed the task: recorded as such, never as a number
                log.warning("%s %s: %s", label, stage, exc)
                row.update({"status": "diverged", "message": str(exc)})
            rows.append(row)
            kp = np.einsum("tii->ti", imp.Kp)
            kv = np.einsum("tii->ti", imp.Kv)
            arrays.update({f"{stage}.t_s": imp.t, f"{stage}.Kp": kp, f"{stage}.Kv": kv, f"{stage}.stage": warp.stage,
                           f"{stage}.plan_Kp": np.einsum("tnii->tni", plan.Kp), f"{stage}.pos_m": plan.pos_m,
                           f"{stage}.force_N": plan.force_N})
            if ml is not None:
                ml.log_metric("stages_done", i + 1, step=i + 1)
        df = pd.DataFrame(rows)
        atomic_write_text(cell / "results.csv", df.to_csv(index=False, float_format="%.8g"))
        save_arrays(cell / "plan.npz", arrays, {"method": c.method.variant, "scene": scene, "seed": c.seed,
                                                "settings": settings.to_dict()})
        metrics = {}
        for r in rows:
            for k, v in r.items():
                if isinstance(v, float) and np.isfinite(v):
                    metrics[f"{r['stage']}.{k}"] = v
            metrics[f"{r['stage']}.diverged"] = float(r["status"] != "ok")
        if ml is not None:
            ml.log_metrics({re.sub(r"[^0-9A-Za-z_\-. /]", "_", k): v for k, v in metrics.items()})
            ml.log_artifact(str(cell / "results.csv"), artifact_path="files")
        atomic_write_text(cell / "metrics.json", json.dumps({"metrics": metrics, "config_hash": h,
                                                             "status": [r["status"] for r in rows]},
                                                            indent=2, sort_keys=True))
    log.info("%s:\n%s", label, df.drop(columns=["message"]).to_string())
    return cell / "metrics.json"


# ------------------------------------------------------------------ aggregate
def _claims_file(study: str) -> Path:
    return CONF_DIR / "claims" / f"{study}.yaml"


def load_claims(study: str) -> list[dict]:
    """Claims of the paper checked by a study (``conf/claims/<study>.yaml``; read by aggregate only)."""
    f = _claims_file(study)
    if not f.exists():
        return []
    return list(OmegaConf.to_container(OmegaConf.load(f), resolve=True).get("claims", []))


def _fmt(m: float, sd: float, scale: float, n_ok: int, n: int) -> str:
    if n_ok == 0:
        return f"failed {n}/{n}"
    s = f"{m * scale:.3g} ± {(0.0 if not np.isfinite(sd) else sd) * scale:.2g}"
    if n_ok < n:
        s += f" ({n - n_ok}/{n} failed)"
    return s


def aggregate_deformable(cfg: DictConfig, c: LfdConfig) -> Path:
    """Study table (mean ± sd over seeds), paper numbers, claims, figures."""
    from ..experiments.deformable import METHOD_LABELS, PRIMARY_METRICS
    from ..plots.deformable import plot_gains, plot_metric_sweep, plot_warped, save_figure

    study_dir = Path(cfg.paths.study_dir)
    task = c.study.task
    frames = []
    for sc in c.study.scenes:
        for v in c.study.variants:
            for s in c.study.seeds:
                p = study_dir / f"{scene_label(parse_scene(sc))},{v},seed={s}" / "results.csv"
                if not p.exists():
                    raise FileNotFoundError(f"{p} is missing: run `python -m lfd execute study={c.study.name} "
                                            f"task={task} {' '.join(parse_variant(v))} scene='{sc}' "
                                            f"seed={s}` first")
                frames.append(pd.read_csv(p).assign(scene=scene_label(parse_scene(sc)), variant=v, seed=s))
    df = pd.concat(frames, ignore_index=True)
    atomic_write_text(study_dir / "all_cells.csv", df.drop(columns=["message"], errors="ignore").to_csv(
        index=False, float_format="%.8g"))
    metrics = [m for m in PRIMARY_METRICS[task] if m[0] in (c.study.stages or _stages(task))]
    rows = []
    for (sc, v), g in df.groupby(["scene", "variant"], sort=False):
        row = {"scene": sc, "variant": v, "n_seeds": int(g.seed.nunique())}
        for stage, key, *_ in metrics:
            gs = g[g.stage == stage]
            ok = gs[gs.status == "ok"]
            vals = ok[key].astype(float) if key in ok else pd.Series(dtype=float)
            row[f"{stage}.{key}.mean"] = float(vals.mean()) if len(vals) else np.nan
            row[f"{stage}.{key}.sd"] = float(vals.std()) if len(vals) > 1 else 0.0
            row[f"{stage}.n_ok"] = int(len(ok))
        rows.append(row)
    summary = pd.DataFrame(rows)
    atomic_write_text(study_dir / "summary.csv", summary.to_csv(index=False, float_format="%.6g"))
    name = c.study.table or "table"
    lines = [f"# {c.study.paper}: {c.study.name}", "",
             f"Task `{task}`, test scenes {list(c.study.scenes)}, demos at the default size; mean ± sd over seeds "
             f"{list(c.study.seeds)} (scene and demo seeds). A failed cell is one whose simulation diverged "
             "(e.g. a stiff controller pulling the rope far past its length): counted, never averaged."]
    files = [study_dir / "summary.csv"]
    for stage, key, title, scale, unit, lower in metrics:
        tab = summary.pivot(index="scene", columns="variant", values=f"{stage}.{key}.mean")
        cells = pd.DataFrame(index=tab.index, columns=tab.columns, dtype=object)
        for r in summary.itertuples(index=False):
            rd = r._asdict() if hasattr(r, "_asdict") else dict(zip(summary.columns, r))
            rd = dict(zip(summary.columns, r))
            cells.loc[rd["scene"], rd["variant"]] = _fmt(rd[f"{stage}.{key}.mean"], rd[f"{stage}.{key}.sd"], scale,
                                                        rd[f"{stage}.n_ok"], rd["n_seeds"])
        cells = cells[[v for v in c.study.variants if v in cells.columns]]
        cells.columns = [METHOD_LABELS.get(parse_variant(v)[0].split("=")[1], v) + _variant_suffix(v) for v in cells.columns]
        lines += ["", f"## {title} [{unit}] ({'lower' if lower else 'higher'} is better)", "",
                  cells.rename_axis("scene").to_markdown()]
    paper = (c.study.params or {}).get("paper")
    if paper:
        unit = paper.get("unit", "")
        ptab = pd.DataFrame({METHOD_LABELS.get(k, k): v for k, v in paper.items() if k not in ("unit", "note")},
                            index=[str(s) for s in c.study.scenes])
        lines += ["", f"## Paper [{unit}]", "", ptab.rename_axis("scene").to_markdown()]
        if paper.get("note"):
            lines += ["", str(paper["note"])]
    # claims: evaluated from the summary only
    from .sculpt_generalize import evaluate_claim

    claims_rows = []
    for cl in load_claims(c.study.name):
        sc = scene_label(parse_scene(cl.get("scene", "")))
        col = f"{cl['stage']}.{cl['metric']}.mean"
        sub = summary[summary.scene == sc]
        means = {}
        for r in sub.itertuples(index=False):
            rd = dict(zip(summary.columns, r))
            tok = parse_variant(rd["variant"])[0].split("=")[1]
            val = rd[col]
            means[tok] = -val if cl.get("higher_is_better") else val
        held, ours = evaluate_claim(cl["relation"], means, approx=float(cl.get("approx", 1.5)))
        if cl.get("higher_is_better"):
            ours = re.sub(r"\((-?[0-9.e+-]+)\)", lambda m: f"({-float(m.group(1)):.3g})", ours)
        claims_rows.append({"claim": cl["text"], "scene": sc, "metric": f"{cl['stage']}.{cl['metric']}",
                            "paper": cl["relation"], "ours": ours, "held": "held" if held else "not held"})
    if claims_rows:
        claims = pd.DataFrame(claims_rows)
        atomic_write_text(study_dir / "claims.csv", claims.to_csv(index=False))
        lines += ["", "## Claims of the paper", "", claims.to_markdown(index=False)]
        files.append(study_dir / "claims.csv")
    # figures
    s0 = c.study.seeds[0]
    if len(c.study.scenes) > 1 and len(metrics):
        stage, key, title, scale, unit, lower = metrics[0]
        fig = plot_metric_sweep(summary, f"{stage}.{key}", title=f"{c.study.name}: {title} (mean ± sd over seeds)",
                                scale=scale, unit=unit, variant_order=list(c.study.variants))
        files.append(save_figure(fig, study_dir / "sweep.png"))
    warped = Path(str(cfg.paths.results_dir)) / "warped" / task
    sc0 = scene_label(parse_scene(c.study.scenes[-1]))
    first_stage = (c.study.stages or _stages(task))[0]
    wfile = warped / f"{sc0},seed={s0}" / f"{first_stage}.npz"
    if wfile.exists():
        a, _ = load_arrays(wfile)
        files.append(save_figure(plot_warped(a, title=f"{task} ({sc0}, seed {s0}): demos warped into the test scene"),
                                 study_dir / "warped_demos.png"))
    ours_v = [v for v in c.study.variants if v.startswith("method=ours")]
    if ours_v:
        pfile = study_dir / f"{sc0},{ours_v[0]},seed={s0}" / "plan.npz"
        if pfile.exists():
            a, _ = load_arrays(pfile)
            files.append(save_figure(plot_gains(a, first_stage, title=f"{task} ({sc0}, seed {s0}): learned Kp over time"),
                                     study_dir / "gains.png"))
    # headline figure for the Snakemake report
    import shutil

    from ..data import atomic_path

    main = study_dir / ("sweep.png" if (study_dir / "sweep.png").exists() else "gains.png")
    if not main.exists():
        main = study_dir / "warped_demos.png"
    if main.exists():
        with atomic_path(study_dir / "figure.png") as tmp:
            shutil.copyfile(main, tmp)
    else:
        from ..plots.deformable import placeholder

        save_figure(placeholder("no figure: no warped demos or plans found"), study_dir / "figure.png")
    lines += ["", "Figures: " + ", ".join(f"[{f.name}]({f.name})" for f in files if f.suffix == ".png")]
    ba = [study_dir / f"{sc0},{v},seed={s0}" / f"{st}_before_after.png" for v in c.study.variants
          for st in (c.study.stages or _stages(task))]
    ba = [f for f in ba if f.exists()]
    if ba:
        lines += ["", "Before/after renders (seed " + str(s0) + ", " + sc0 + "): " + ", ".join(
            f"[{f.parent.name.split(',seed=')[0].split(',', sc0.count(',') + 1)[-1]} {f.stem.split('_')[0]}]"
            f"({f.relative_to(study_dir)})" for f in ba)]
    atomic_write_text(study_dir / f"{name}.md", "\n".join(lines) + "\n")
    files.append(study_dir / f"{name}.md")
    if c.tracking.enabled:
        with tracking.study_parent_run(c.tracking, cfg.paths.tracking_init, c.study.name) as ml:
            mets = {}
            for r in summary.itertuples(index=False):
                rd = dict(zip(summary.columns, r))
                for stage, key, *_ in metrics:
                    v = rd[f"{stage}.{key}.mean"]
                    if np.isfinite(v):
                        mets[re.sub(r"[^0-9A-Za-z_\-. /]", "_", f"{stage}.{key}.{rd['scene']}.{rd['variant']}")] = float(v)
            ml.log_metrics(mets)
            for f in files:
                ml.log_artifact(str(f), artifact_path="files")
    log.info("wrote %s", study_dir / f"{name}.md")
    return study_dir / f"{name}.md"


def _variant_suffix(v: str) -> str:
    extra = parse_variant(v)[1:]
    return (" (" + ", ".join(e.split(".")[-1] for e in extra) + ")") if extra else ""
