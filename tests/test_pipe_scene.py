"""The pipe task on two Franka Pandas with their collisions on (paper 001, Fig. 6).

The scene must be one two arms can execute: both rope legs' ends held by two Franka Hands at once
(a hand spans 0.213 m along its finger axis, which points along y with the fingers down), the
arms parked apart, and every point of the teacher's task (the legs' ends, then up to
``pull_distance_m (1 + stop_jitter)`` = 0.40 m outward along each tail, rising ``lift_m`` = 0.1 m)
reachable by the fingertips with the fingers pointing down. The facts checked here are physical:
the world builds (the arms do not start inside each other), the settled rope is on the pipe, the
two arms' meshes are apart, the tails are straight where the teacher reads its pull direction, and
the inverse kinematics of the parked arms reaches the task within 1 cm.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pybullet as p
import pytest
from omegaconf import OmegaConf

from lfd.config import CONF_DIR
from lfd.sim.joint_execution import joint_trajectory
from lfd.sim.params import PIPE_TEACHER_DEFAULTS
from lfd.sim.pipe import PipeWorld

DOWN = np.asarray(p.getQuaternionFromEuler([math.pi, 0.0, 0.0]))  # fingers pointing down


def _study_lengths() -> list[float]:
    """The rope lengths (m) of the rope_pipe study's scenes (``conf/study/rope_pipe.yaml``)."""
    scenes = OmegaConf.load(CONF_DIR / "study" / "rope_pipe.yaml").scenes
    out = []
    for sc in scenes:
        kv = dict(item.split("=") for item in str(sc).split(","))
        out.append(float(kv["length_m"]))
    return out


LENGTHS = _study_lengths()
SCENES = [(L, s) for L in LENGTHS for s in range(5)]


def _task_path(world: PipeWorld, n_reach: int = 30, step_m: float = 0.01) -> np.ndarray:
    """Fingertip path (T, 2, 3) m of the teacher's task as far as it can aim: start -> the legs' ends
    (at the teacher's grasp height) -> the farthest pull (straight, as its minimum-jerk pull is)."""
    tp = PIPE_TEACHER_DEFAULTS
    nd = world.nodes()
    ends = nd[[0, -1]].copy()
    o = ends - nd[[3, -4]]
    o[:, 2] = 0.0
    o /= np.linalg.norm(o, axis=1, keepdims=True)
    ends[:, 2] = np.maximum(ends[:, 2], tp["grasp_clearance_m"])
    pull_end = ends + o * tp["pull_distance_m"] * (1.0 + tp["stop_jitter"]) + np.array([0.0, 0.0, tp["lift_m"]])
    start, _ = world.robot.ee_pose()
    a = np.linspace(0.0, 1.0, n_reach)[:, None, None]
    n_pull = int(math.ceil(np.linalg.norm(pull_end - ends, axis=1).max() / step_m)) + 1
    b = np.linspace(0.0, 1.0, n_pull)[:, None, None]
    return np.concatenate([start[None] + a * (ends - start)[None], ends[None] + b * (pull_end - ends)[None]])


def test_the_studies_use_the_pandas_on_the_pipe():
    task = OmegaConf.load(CONF_DIR / "task" / "pipe.yaml")
    assert task.params.mode == "panda"
    assert LENGTHS and all(1.0 <= L <= 3.0 for L in LENGTHS)


@pytest.mark.parametrize("length_m,seed", SCENES)
def test_pipe_world_builds_on_the_pandas_and_the_arms_reach_the_task(length_m, seed):
    with PipeWorld({"mode": "panda", "length_m": length_m}, seed=seed) as w:
        # the settled rope is wrapped round the pipe
        m = w.metrics()
        assert m["on_pipe"] == 1.0 and m["wraps"] >= 0.75, m
        assert w.stretch_ratio() < 1.05
        ids = w.robot.ids
        # the arms stand apart and their links, hands and fingers do not touch (the hands are above the ends)
        bases = np.array([p.getBasePositionAndOrientation(b, physicsClientId=w.cid)[0] for b in ids])
        assert np.linalg.norm(bases[1, :2] - bases[0, :2]) >= 0.5
        gap = min((c[8] for c in p.getClosestPoints(ids[0], ids[1], 1.0, physicsClientId=w.cid)), default=1.0)
        assert gap > 0.05, f"the two arms' meshes are {100 * gap:.1f} cm apart"
        # the tails are straight where the teacher reads its pull direction (end and 4th node from it)
        nd = w.nodes()
        near = nd[[0, -1]] - nd[[3, -4]]
        far = nd[[3, -4]] - nd[[8, -9]]
        cos = (
            np.sum(near[:, :2] * far[:, :2], 1)
            / np.linalg.norm(near[:, :2], axis=1)
            / np.linalg.norm(far[:, :2], axis=1)
        )
        assert np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max() < 5.0
        # the pulls diverge: the hands move apart as they pull
        path = _task_path(w)
        assert np.linalg.norm(np.diff(path[-1, :, :2], axis=0)) > np.linalg.norm(np.diff(path[30, :, :2], axis=0))
        # the parked arms' fingertips reach the legs' ends and the teacher's farthest pull, fingers down
        q0, _ = w.robot.arms.joint_state()
        _, info = joint_trajectory(
            w.robot.arms,
            path,
            np.broadcast_to(DOWN, path.shape[:2] + (4,)),
            np.arange(path.shape[0], dtype=float),
            q0,
            tol_m=10.0,
            smooth_s=0.0,
            return_info=True,
        )
        err = info["fk_error_m"]
        assert err.max() <= 0.01, f"IK misses the pipe task by {100 * err.max():.1f} cm"


def test_a_legs_layout_two_hands_cannot_hold_is_refused():
    # legs side by side (no spread): their ends lie 3 cm apart, inside one Franka Hand's 0.213 m
    with pytest.raises(ValueError, match="two Franka Hands need"):
        PipeWorld({"mode": "panda", "leg_angle_rad": 0.0, "settle_s": 0.0}, seed=0)


@pytest.mark.slow
def test_one_pipe_demo_on_the_pandas_keeps_the_rope_on_the_pipe(tmp_path):
    """One demonstration as the studies record it (teacher pass, then a stiff joint replay) runs without
    divergence, keeps the rope on the pipe, grasps both ends and pulls the rope taut."""
    from lfd.data import load_demo
    from lfd.sim.deformable import synthesize

    t0 = time.perf_counter()
    (path,) = synthesize("pipe", {"mode": "panda"}, seed=0, n_demos=1, out_dir=tmp_path)
    meta = load_demo(path, kind="pipe").meta
    for key in ("teacher_metrics_after", "metrics_after_replay"):
        m = meta[key]
        assert m["on_pipe"] == 1.0 and m["slipped"] == 0.0 and m["missed_grasp"] == 0.0, (key, m)
        assert m["tension_N"] > 2.0, (key, m)
    assert meta["replay_pos_error_max_m"] < 0.01
    assert time.perf_counter() - t0 < 300.0
