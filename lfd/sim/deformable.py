"""Entry points of the PyBullet deformable-object tasks (paper 001, Sec. VII).

``python -m lfd synth task=rope`` calls :func:`synthesize`; a later study
executes a learned plan with :func:`run_episode`.

Tasks and stages
----------------
==============  ===============  ============================================================
task            stages           world / teacher
==============  ===============  ============================================================
``rope``        ``tighten``      :mod:`lfd.sim.rope` (loose overhand knot, pull both ends)
``whiteboard``  ``erase``        :mod:`lfd.sim.whiteboard` (eraser pressed along a raster path)
``towel``       ``straighten``,  :mod:`lfd.sim.towel` (crumpled cloth, deformable world;
                ``fold``         stage 2 starts flat and folds it in half)
``pipe``        ``wrap``         :mod:`lfd.sim.pipe` (rope around a fixed pipe, pulled taut)
==============  ===============  ============================================================

Each task's spec (:mod:`lfd.tasks`, ``TaskSpec.defaults``) holds every world and
teacher parameter of a task (flat, SI units; see the task modules for their meaning)
plus ``record_dt_s``, the sampling period of the recorded demos.

Robot modes (``mode``): ``"panda"`` (7-DOF Franka Pandas under joint torque
control: two arms for the rope, pipe and towel, one holding the eraser on the
whiteboard; the studies' default in ``conf/task/*.yaml``, as the paper ran its
PR2's arms) and ``"floating"`` (task-space floating grippers with the Panda's
Cartesian inertia, the option). The teachers drive either robot through the
same ``step(q_des, qd_des, u_ff, Kp, Kv)`` interface (on the Pandas by
:class:`lfd.sim.robot.PandaTaskSpace`, a person teleoperating the arms);
:func:`run_episode` executes a learned plan on the Pandas in joint space
(paper 001, Sec. VI-D, :mod:`lfd.sim.joint_execution`).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lfd.control.plan import ControllerPlan
from lfd.data import Demo, load_demo, save_demo
from lfd.sim.params import COMMON as _COMMON
from lfd.sim.pybullet_util import write_cloud_ply
from lfd.sim.world import World, execute_plan
from lfd.tasks import TaskSpec, demo_seed, get_task, registry

log = logging.getLogger(__name__)

__all__ = [
    "TASKS",
    "load_task_demo",
    "synthesize",
    "run_episode",
    "make_world",
    "teacher_plan",
    "scene_cloud",
    "split_params",
    "render_rgb",
]


#: ``task -> TaskSpec`` of every deformable task (:func:`lfd.tasks.registry`); a spec imports its
#: world only when :attr:`~lfd.tasks.TaskSpec.world` is first used, so a job of one task neither
#: loads nor depends on another task's world (its Snakemake rule's code inputs).
TASKS: Mapping[str, TaskSpec] = registry()


def _spec(task: str) -> TaskSpec:
    return get_task(task)


def load_task_demo(path: str | Path, task: str) -> Demo:
    """The demonstration of a deformable ``task`` in ``path`` (:func:`lfd.data.load_demo` with
    ``kind=task``), after importing the task's world module, which registers its demo schema:
    :data:`TASKS` imports a world only when its task is first used."""
    _spec(task).world  # imports the world module, which registers the demo schema
    return load_demo(path, kind=task)


def split_params(task: str, params: dict | None) -> tuple[dict, dict, dict]:
    """Split a flat parameter dict into ``(world, teacher, common)`` dicts.

    Raises
    ------
    ValueError
        On a key that is not one of the task's parameters; the message names it.
    """
    spec = _spec(task)
    params = _plain(params)
    unknown = sorted(set(params) - set(spec.defaults))
    if unknown:
        raise ValueError(f"unknown {task} parameter(s) {unknown}; known: {sorted(spec.defaults)}")
    from lfd.sim.params import check_ranges

    check_ranges({**spec.defaults, **params}, spec.ranges)
    world = {k: v for k, v in params.items() if k in spec.world_defaults}
    teacher = {k: v for k, v in params.items() if k in spec.teacher_defaults}
    common = dict(_COMMON)
    common.update({k: v for k, v in params.items() if k in _COMMON})
    return world, teacher, common


def _plain(params) -> dict:
    """A plain ``dict`` of JSON-able values (accepts OmegaConf ``DictConfig``; sequences become lists)."""
    out = {}
    for k, v in dict(params or {}).items():
        if not isinstance(v, (str, bytes, int, float, bool, type(None))) and hasattr(v, "__iter__"):
            v = [x for x in v]
        out[str(k)] = v
    return out


def _stage(task: str, stage: str | None) -> str:
    stages = _spec(task).stages
    if stage is None:
        return stages[0]
    if stage not in stages:
        raise ValueError(f"unknown stage {stage!r} for task {task!r}; known stages: {list(stages)}")
    return stage


def make_world(task: str, params: dict | None, seed: int, stage: str | None = None) -> World:
    """Build (and settle) the world of ``task`` (at ``stage``) for scene ``seed``."""
    world_p, _, _ = split_params(task, params)
    st = _stage(task, stage)
    spec = _spec(task)
    if len(spec.stages) > 1:
        return spec.world(world_p, seed=seed, stage=st)
    return spec.world(world_p, seed=seed)


def teacher_plan(
    task: str, world: World, seed: int, params: dict | None = None, stage: str | None = None
) -> ControllerPlan:
    """The scripted demonstrator's plan for ``world`` (privileged state)."""
    _, teacher_p, _ = split_params(task, params)
    _stage(task, stage)
    return _spec(task).teacher(world, seed, teacher_p)


def scene_cloud(task: str, params: dict | None, seed: int, stage: str | None = None) -> np.ndarray:
    """Rendered initial point cloud (P, 3) m of scene ``seed`` (what a learner registers to)."""
    with make_world(task, params, seed, stage) as world:
        return world.cloud()


def _record_every(world: World, common: dict) -> int:
    return max(1, int(round(common["record_dt_s"] / world.dt)))


def synthesize(
    task: str, params: dict | None, seed: int, n_demos: int, out_dir: Path, stage: str | None = None
) -> list[Path]:
    """Record ``n_demos`` scripted demonstrations of ``task`` into ``out_dir``.

    Demo ``k`` uses scene and teacher seed :func:`demo_seed` ``(seed, k)``, so
    demos differ (object placement and shape, teacher speed, force and noise)
    and the same call reproduces the same files. On the Pandas (``mode:
    panda``) each demo is recorded as paper 001 recorded its kinesthetic
    demonstrations (Sec. VII, :mod:`lfd.sim.replay`): the teacher's plan is run
    in the scene (the teacher pass, in joint space by
    :func:`lfd.sim.joint_execution.execute_joint_plan`), then the scene is
    rebuilt from the same seed and the robot replays the teacher pass's joint
    trajectory with stiff joint position control, recording the end-effector
    forces from its joint torques. The replay's poses and forces are the
    demo; the teacher pass's positions and forces are kept as the optional
    channels ``teacher_pos_m`` and ``teacher_force_N``, both passes' outcomes and
    the replay's tracking error in the meta (``teacher_metrics_after``,
    ``metrics_after_replay``, ``replay_pos_error_max_m``,
    ``replay_pos_error_rms_m``, ``replay_max_joint_error_rad``). On floating
    grippers the teacher's plan is executed once and recorded.

    Parameters
    ----------
    task : str
        ``"rope"``, ``"whiteboard"``, ``"towel"`` or ``"pipe"``.
    params : dict
        Overrides of the task's defaults (``TaskSpec.defaults``); unknown keys raise ``ValueError``.
    seed : int
        Master seed.
    n_demos : int
        Number of demonstrations (the paper uses 5 per stage).
    out_dir : path
        Output directory; receives ``demo_{k}.npz`` and ``cloud_{k}.ply``.
    stage : str, optional
        Stage name (default: the task's first stage).

    Returns
    -------
    list of Path
        The ``demo_{k}.npz`` files, in order.
    """
    if int(n_demos) < 1:
        raise ValueError(f"n_demos must be >= 1, got {n_demos}")
    stage = _stage(task, stage)
    spec = _spec(task)
    world_p, _, _ = split_params(task, params)  # also refuses an unknown or out-of-range parameter
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    joint = {**spec.world_defaults, **world_p}.get("mode", "floating") == "panda"
    paths = []
    try:
        from tqdm import tqdm

        it = tqdm(range(int(n_demos)), desc=f"synth {task}/{stage}", disable=None)
    except ImportError:  # pragma: no cover
        it = range(int(n_demos))
    for k in it:
        s = demo_seed(seed, k)
        t0 = time.perf_counter()
        ch, info, plan, cloud, before, after, jlog, every = _teacher_demo(task, params, s, stage, k, joint)
        replay_meta = {}
        if joint:  # pass 2 of 2: the robot replays the joint trajectory stiffly in the same scene, recording forces
            ch, replay_meta = _replay_demo(task, params, s, stage, plan, ch, jlog, every, after)
            after = replay_meta["metrics_after_replay"]
        ch["cloud_m"] = cloud
        meta = {
            "task": task,
            "stage": stage,
            "stage_names": _stage_names(task, stage),
            "seed": int(seed),
            "demo_index": k,
            "demo_seed": s,
            "params": _plain({**spec.defaults, **_plain(params)}),
            "metrics_before": before,
            "metrics_after": after,
            "teacher": plan.meta,
            "steps": info["steps"],
            "steps_per_s": info["steps_per_s"],
            "wall_s": time.perf_counter() - t0,
            **replay_meta,
        }
        path = out_dir / f"demo_{k}.npz"
        save_demo(path, Demo(kind=spec.schema_kind, channels=ch, meta=meta))
        write_cloud_ply(out_dir / f"cloud_{k}.ply", cloud)
        log.info(
            "%s demo %d: %s -> %s (%.1f s wall, %.0f steps/s)",
            task,
            k,
            _fmt(before),
            _fmt(after),
            meta["wall_s"],
            info["steps_per_s"],
        )
        paths.append(path)
    return paths


def _teacher_demo(task: str, params: dict | None, s: int, stage: str, k: int, joint: bool):
    """The teacher pass of demo ``k`` (scene and teacher seed ``s``): build the scene, plan, execute.

    Returns ``(channels, info, plan, cloud, metrics before, metrics after, joint log or None,
    record_every)``; on the Pandas (``joint``) the plan is executed in joint space and its joint
    log is what the replay follows (:func:`_replay_demo`).
    """
    spec = _spec(task)
    _, teacher_p, common = split_params(task, params)
    jlog = None
    with make_world(task, params, s, stage) as world:
        every = _record_every(world, common)
        cloud = world.cloud()
        before = world.metrics()
        plan = spec.teacher(world, s, teacher_p)
        if joint and hasattr(world, "park_for_plan"):  # the robot parks for what it will do
            world.park_for_plan(plan.pos_m)
        if joint:  # pass 1 of 2 (Sec. VII): the demonstrator moves the arms through the task
            from lfd.sim.replay import teacher_pass

            ch, info, jlog = teacher_pass(world, plan, every, settle_after_s=common["settle_after_s"])
            if info["unreachable"]:
                raise ValueError(
                    f"{task}/{stage} demo {k} (seed {s}): the teacher's plan leaves the Pandas' "
                    f"workspace (IK misses it by {100 * info['max_fk_error_m']:.1f} cm); move the "
                    "arms' bases (the task's panda_* parameters) so the demonstration is reachable"
                )
        else:
            ch, info = execute_plan(world, plan, record_every=every, settle_after_s=common["settle_after_s"])
        after = world.metrics()
    return ch, info, plan, cloud, before, after, jlog, every


def _replay_demo(task, params, s, stage, plan, teach_ch: dict, jlog, every: int, teacher_after: dict):
    """Pass 2 of a demo on the Pandas: the scene rebuilt from seed ``s``, the teacher pass's joint
    trajectory replayed stiffly, the forces recorded from the joint torques (:mod:`lfd.sim.replay`).

    Returns the demo's channels (the replay's, plus the teacher pass's ``teacher_pos_m`` and
    ``teacher_force_N``) and the replay's meta (both passes' outcomes, the tracking error).
    """
    from lfd.sim.replay import REPLAY_KP, replay_joint_trajectory, tracking_error

    t_log, th_log, thd_log = jlog.as_arrays()
    with make_world(task, params, s, stage) as world:
        if hasattr(world, "park_for_plan"):
            world.park_for_plan(plan.pos_m)
        ch, rinfo = replay_joint_trajectory(world, t_log, th_log, thd_log, teach_ch["grip"], teach_ch["stage"], every)
        replay_after = world.metrics()
    replay_meta = {
        "recording": "teacher pass, then stiff joint replay (paper 001, Sec. VII)",
        "teacher_metrics_after": teacher_after,
        "metrics_after_replay": replay_after,
        "replay_kp_Nm_rad": REPLAY_KP.tolist(),
        "replay_max_joint_error_rad": rinfo["max_joint_error_rad"],
        **tracking_error(teach_ch, ch),
    }
    ch["teacher_pos_m"] = teach_ch["pos_m"][: ch["pos_m"].shape[0]]
    ch["teacher_force_N"] = teach_ch["force_N"][: ch["pos_m"].shape[0]]
    return ch, replay_meta


def _stage_names(task: str, stage: str) -> list[str]:
    return _spec(task).phase_names(stage)


def _fmt(m: dict) -> str:
    return ", ".join(f"{k}={v:.4g}" for k, v in m.items())


def run_episode(
    task: str,
    params: dict | None,
    seed: int,
    controller_plan: ControllerPlan | dict,
    stage: str | None = None,
    return_recording: bool = False,
    joint_space: bool | None = None,
    return_images: bool = False,
) -> dict[str, Any]:
    """Execute a (learned) plan in scene ``seed`` and return the task metrics.

    The scene is rebuilt exactly as :func:`scene_cloud` / :func:`synthesize`
    build it for the same ``task``, ``params`` and ``seed``, the plan is run by
    the world's robot through ``step(q_des, qd_des, u_ff, Kp, Kv)``, and the
    metrics are read from the final simulator state (independent of the
    controller).

    Parameters
    ----------
    task, params, seed, stage
        As in :func:`synthesize` (``seed`` is the scene seed, e.g. a
        :func:`demo_seed`).
    controller_plan : ControllerPlan or dict
        Mean trajectory, velocities, feed-forward forces, gains, grip and
        stage per time step (see :class:`lfd.sim.world.ControllerPlan`); a dict
        is passed to ``ControllerPlan.from_dict``.
    return_recording : bool
        Also return the recorded channels under ``"recording"``.
    return_images : bool
        Also return top-down RGB renders (TinyRenderer) of the scene before and
        after the plan under ``"images"`` (``{"before", "after"}``, (H, W, 3) uint8).
    joint_space : bool, optional
        Execute by joint-space variable impedance (paper 001, Sec. VI-D:
        IK-optimised joint trajectory, ``Kθ = Jᵀ K J + Kθ,pd``; see
        :func:`lfd.sim.joint_execution.execute_joint_plan`) instead of the
        task-space controller. Needs the Panda arms (``mode: panda``);
        ``True`` on floating grippers raises ``ValueError``. Default (None):
        joint space on the Pandas (the paper's execution), task space on the
        floating grippers.

    Returns
    -------
    dict
        Final task metrics (e.g. ``loop_diameter_m``, ``coverage``,
        ``erased_fraction``), ``initial_<metric>`` of the scene before the
        plan, plus ``wall_s`` and ``steps_per_s``.

    Raises
    ------
    lfd.sim.pybullet_util.SimulationDiverged
        If the simulation blows up (never returned as a metric).
    """
    plan = (
        controller_plan
        if isinstance(controller_plan, ControllerPlan)
        else ControllerPlan.from_dict(dict(controller_plan))
    )
    world_p, _, common = split_params(task, params)
    mode = {**_spec(task).world_defaults, **world_p}.get("mode", "floating")
    if joint_space is None:
        joint_space = mode == "panda"
    if joint_space:
        if mode != "panda":
            raise ValueError(
                f"run_episode(joint_space=True) needs the Panda arms: set params mode: panda for task "
                f"{task!r} (got mode: {mode}; only tasks with a 'mode' parameter support it)"
            )
        from lfd.sim.joint_execution import execute_joint_plan
    images = {}
    with make_world(task, params, seed, stage) as world:
        park = world.park_for_plan(plan.pos_m) if joint_space and hasattr(world, "park_for_plan") else {}
        before = world.metrics()
        if return_images:
            images["before"] = render_rgb(world)
        run = execute_joint_plan if joint_space else execute_plan
        ch, info = run(world, plan, record_every=_record_every(world, common), settle_after_s=common["settle_after_s"])
        after = world.metrics()
        if return_images:
            images["after"] = render_rgb(world)
    out: dict[str, Any] = dict(after)
    if return_images:
        out["images"] = images
    out.update({f"initial_{k}": v for k, v in before.items()})
    out["wall_s"] = info["wall_s"]
    out["steps_per_s"] = info["steps_per_s"]
    out["joint_space"] = float(bool(joint_space))
    if joint_space:  # the plan's reach on the arms: refused (held pose) when IK misses a target by > tol
        out["unreachable"] = float(info.get("unreachable", 0.0))
        out["max_fk_error_m"] = float(info["max_fk_error_m"])
        out.update(park)  # where a mobile robot parked for its plan (towel: lfd.sim.towel.TowelWorld.park_for_plan)
    if return_recording:
        out["recording"] = ch
    return out


def render_rgb(world: World, width: int = 400, height: int = 300) -> np.ndarray:
    """Top-down RGB image (H, W, 3) uint8 of a world (its own camera if it has one)."""
    import pybullet as p

    from lfd.sim.pybullet_util import Camera

    if hasattr(world, "camera"):
        cam = world.camera()
    else:  # the whiteboard: look down at the board centre
        cam = Camera(eye=(0.0, -1e-3, 1.0), target=(0.0, 0.0, 0.0), up=(0, 1, 0))
    cam = Camera(
        eye=tuple(cam.eye),
        target=tuple(cam.target),
        up=tuple(cam.up),
        width=width,
        height=height,
        fov_deg=cam.fov_deg,
        near=cam.near,
        far=cam.far,
    )
    img = p.getCameraImage(
        width, height, cam.view(), cam.projection(), renderer=p.ER_TINY_RENDERER, physicsClientId=world.cid
    )
    return np.asarray(img[2], np.uint8).reshape(height, width, 4)[:, :, :3]


def plan_from_demo(
    demo: Demo, Kp: float = 1500.0, damping_ratio: float = 1.0, mass_kg: float = 6.5, with_force: bool = False
) -> ControllerPlan:
    """A replay plan from a recorded demo (positions, optionally its forces) with constant gains.

    Useful as the "kinematic baseline" of the paper (high-gain PD on the
    demonstrated trajectory) and for tests.
    """
    t = demo["t_s"] - demo["t_s"][0]
    pos = demo["pos_m"]
    vel = np.gradient(pos, t, axis=0)
    n = pos.shape[1]
    force = demo["force_N"] if with_force else np.zeros_like(pos)
    kv = 2.0 * damping_ratio * math.sqrt(Kp * mass_kg)
    grip = demo["grip"] if "grip" in demo else np.ones((t.size, n), int)
    quat = demo["quat_xyzw"] if "quat_xyzw" in demo else None
    return ControllerPlan(t, pos, vel, force, Kp, kv, grip, demo["stage"], quat)
