"""The towel in the Pandas' fingers: a pinch transmits at most the grip limit, then the cloth slips out.

Physical facts tested (:mod:`lfd.sim.towel`, :meth:`TowelWorld.handle_slips`):

* A pinch pulled away from a held far edge slips out at 0.8-1.1x the grip limit (42 N: the Franka
  Hand's 70 N continuous grasp force x friction 0.3 x two pads), measured against an independent
  estimate of the pull: the arm's own force, estimated from its joint torques as the paper's PR2
  did (:meth:`lfd.sim.robot.PandaArms.ee_wrench`), which in the slow pull balances the cloth's.
* Fingers that close with no cloth within the pinch radius hold nothing (a missed grasp, logged
  with its distance).
* Two hands holding a flat towel's near corners hold them one width apart (``straightened`` = 1).
"""

from __future__ import annotations

import logging

import numpy as np
import pybullet as p
import pytest

from lfd.control.plan import ControllerPlan
from lfd.sim.params import GRIP_SLIP_FORCE_N
from lfd.sim.pybullet_util import min_jerk
from lfd.sim.towel import TowelWorld
from lfd.sim.world import execute_plan

SMALL = {"width_m": 0.36, "height_m": 0.24, "crumple": False, "mode": "panda"}


def _plan(t, x0, targets, grip, force=None, soft_axis=None, soft_kp=100.0, t_soft=np.inf):
    """Both arms: min-jerk moves through ``targets`` [(t0, t1, arm, goal)], stiff (1500 N/m), the
    ``soft_axis`` of arm 0 at ``soft_kp`` from ``t_soft`` on, feed-forward ``force`` (T, 2, 3)."""
    pos = np.repeat(np.asarray(x0, float)[None], t.size, axis=0)
    for t0, t1, arm, goal in targets:
        seg = min_jerk(t, t0, t1, pos[np.searchsorted(t, t0), arm], goal)
        pos[t >= t0, arm] = seg[t >= t0]
    Kp = np.broadcast_to(1500.0 * np.eye(3), (t.size, 2, 3, 3)).copy()
    if soft_axis is not None:
        Kp[t >= t_soft, 0, soft_axis, soft_axis] = soft_kp
    Kv = 2.0 * np.sqrt(Kp * 6.5)
    force = np.zeros((t.size, 2, 3)) if force is None else force
    return ControllerPlan(t, pos, np.gradient(pos, t, axis=0), force, Kp, Kv, grip, np.zeros(t.size, int))


def test_towel_pinch_slips_at_the_grip_limit():
    """Arm 0 pinches the middle of a flat towel's near edge, lifts it 8 cm and pulls it towards the
    robot with a feed-forward force ramped to 50 N over 1.2 s (a 100 N/m spring along the pull, stiff across);
    the far edge is held by a fixed bar. The cloth slips out of the fingers once the pull reaches
    the grip limit, before any mesh edge tears (the world raises beyond 2x stretch)."""
    with TowelWorld(SMALL, seed=0) as w:
        nd = w.nodes()
        nx, ny = w.nx, w.ny
        bar = p.createMultiBody(
            0,
            p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.2, 0.01, 0.005], physicsClientId=w.cid),
            -1,
            [0.0, nd[-1, 1] + 0.02, 0.01],
            physicsClientId=w.cid,
        )
        p.setCollisionFilterGroupMask(bar, -1, 0, 0, physicsClientId=w.cid)
        for j in range((ny - 1) * nx, ny * nx):  # the far edge, held
            p.createSoftBodyAnchor(w.towel, j, bar, -1, physicsClientId=w.cid)
        grab = nx // 2
        x0, _ = w.robot.ee_pose()
        corner = nd[grab] + [0.0, 0.0, 0.005]
        tr, t_pull, ramp_s = 0.6, 1.0, 1.2
        t = np.arange(0.0, t_pull + ramp_s + 1e-9, 0.01)
        grip = np.zeros((t.size, 2), int)
        grip[t >= tr, 0] = 1
        force = np.zeros((t.size, 2, 3))
        force[:, 0, 1] = -50.0 * np.clip((t - t_pull) / ramp_s, 0.0, 1.0)
        plan = _plan(
            t,
            x0,
            [(0.0, tr, 0, corner), (tr + 0.05, t_pull - 0.05, 0, corner + [0.0, 0.0, 0.08])],
            grip,
            force,
            soft_axis=1,
            t_soft=t_pull,
        )
        felt = {}  # physics step -> the arm's force on the cloth from its joint torques, before the check
        handle = w.handle_slips

        def record_and_handle():
            if w.robot.grasps[0] is not None:
                felt[w.robot.steps] = w.robot.ee_wrench()[0][0].copy()
            handle()

        w.handle_slips = record_and_handle
        execute_plan(w, plan)
        slips = list(w.robot.slips)
        outcomes = w.outcomes()
    assert [s.arm for s in slips] == [0], slips
    s = slips[0]
    assert 0.8 * GRIP_SLIP_FORCE_N <= s.force_N <= 1.1 * GRIP_SLIP_FORCE_N, s
    assert outcomes["slipped"] == 1.0 and outcomes["slip_force_N"] == pytest.approx(s.force_N)
    # the independent estimate: the arm's force from its joint torques, 10 ms-averaged before the slip
    arm_force = np.linalg.norm(np.mean([felt[k] for k in range(s.step - 9, s.step + 1)], axis=0))
    assert arm_force == pytest.approx(s.force_N, rel=0.1), (arm_force, s.force_N)


def test_towel_grasp_with_no_cloth_within_reach_is_missed(caplog):
    """Fingers closed 10 cm above the towel pinch nothing: ``grasp`` is False, nothing is anchored,
    and the miss is logged at info level with its distance."""
    with TowelWorld(SMALL, seed=0) as w:
        corner = w.nodes()[0] + [0.0, 0.0, 0.10]
        x0, _ = w.robot.ee_pose()
        t = np.arange(0.0, 1.0 + 1e-9, 0.01)
        plan = _plan(t, x0, [(0.0, 0.9, 0, corner)], np.zeros((t.size, 2), int))
        execute_plan(w, plan)
        with caplog.at_level(logging.INFO, logger="lfd.sim.towel"):
            assert w.grasp(0) is False
        assert w.anchors[0] == [] and w.robot.grasps[0] is None
    msgs = [r.getMessage() for r in caplog.records if r.name == "lfd.sim.towel" and r.levelno == logging.INFO]
    assert any("missed grasp" in m and "10." in m for m in msgs), msgs


def test_held_flat_towel_corners_are_one_width_apart():
    """Both hands pinch the near corners of a flat towel and lift them 5 cm: ``straightened`` (the
    largest held-corner span / W) is 1 within the cloth's sag and stretch (2 %); before, 0."""
    with TowelWorld(SMALL, seed=0) as w:
        assert w.metrics()["straightened"] == 0.0
        nd = w.nodes()
        c0, c1, _, _ = w.corner_indices()
        x0, _ = w.robot.ee_pose()
        t = np.arange(0.0, 2.0 + 1e-9, 0.01)
        grip = (t >= 1.2).astype(int)[:, None] * np.ones((1, 2), int)  # 0.4 s to settle on the corners
        up = [0.0, 0.0, 0.05]
        targets = [(0.0, 0.8, k, nd[c] + [0.0, 0.0, 0.005]) for k, c in enumerate((c0, c1))]
        targets += [(1.25, 1.7, k, nd[c] + up) for k, c in enumerate((c0, c1))]
        execute_plan(w, _plan(t, x0, targets, grip))
        assert w.metrics()["straightened"] == pytest.approx(1.0, abs=0.02)
