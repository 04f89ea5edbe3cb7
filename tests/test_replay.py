"""The demonstrations' recording procedure (paper 001, Sec. VII): a teacher pass, then a stiff replay.

Independent facts checked:

* the replay follows the teacher pass's end-effector path within 5 mm (the stiff joint
  control's tracking, :data:`lfd.sim.replay.REPLAY_KP`);
* on a rope end pulled against a fixed anchor, the force the replay records from its joint
  torques equals the rope's tension at the grasp (the grasp constraint's force, read from the
  solver) within 20 %.
"""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from lfd.control.plan import ControllerPlan
from lfd.sim.replay import replay_joint_trajectory, teacher_pass, tracking_error
from lfd.sim.rope import RopeWorld

PARAMS = {"mode": "panda", "length_m": 1.0, "settle_s": 0.2}


def _anchored_rope() -> RopeWorld:
    """A straight 1 m rope along x with its -x end fixed to the table (a fixed constraint)."""
    w = RopeWorld(PARAMS, seed=0, build_knot=False)
    far = w.segments[-1]  # nodes run from +x (segment 0) to -x (the last segment)
    tip = w.nodes()[-1]
    c = p.createConstraint(
        far, -1, -1, -1, p.JOINT_POINT2POINT, [0, 0, 0], [0, 0, w.L / 2], tip.tolist(), physicsClientId=w.cid
    )
    p.changeConstraint(c, maxForce=1e4, physicsClientId=w.cid)
    return w


def _pull_plan(w: RopeWorld, pull_m: float = 0.06, force_N: float = 6.0) -> ControllerPlan:
    """Arm 0 reaches the +x end, grasps it, then pulls outward on a soft spring with a feed-forward force."""
    dt = 0.01
    t = np.arange(0.0, 3.0 + 1e-9, dt)
    start, _ = w.robot.ee_pose()
    end = w.nodes()[0]
    pos = np.repeat(start[None], t.size, 0)
    reach = np.clip(t / 1.0, 0, 1)[:, None]
    s = reach**3 * (10 - 15 * reach + 6 * reach**2)
    pos[:, 0] = start[0] + s * (end - start[0])
    pulling = np.clip((t - 1.2) / 1.0, 0, 1)[:, None]
    pos[:, 0] += pulling * np.array([pull_m, 0.0, 0.0])
    vel = np.gradient(pos, t, axis=0)
    Kp = np.zeros((t.size, 2, 3, 3))
    Kv = np.zeros((t.size, 2, 3, 3))
    kp0 = np.where(t < 1.2, 1500.0, 150.0)
    for k in range(2):
        Kp[:, k] = kp0[:, None, None] * np.eye(3)
        Kv[:, k] = 2.0 * np.sqrt(kp0 * 6.5)[:, None, None] * np.eye(3)
    force = np.zeros((t.size, 2, 3))
    force[:, 0, 0] = force_N * pulling[:, 0]
    grip = np.zeros((t.size, 2), int)
    grip[t >= 1.05, 0] = 1
    stage = (t >= 1.2).astype(int)
    return ControllerPlan(t, pos, vel, force, Kp, Kv, grip, stage)


@pytest.fixture(scope="module")
def passes():
    every = 10
    with _anchored_rope() as w:
        plan = _pull_plan(w)
        teach, info, jl = teacher_pass(w, plan, every)
    t, th, thd = jl.as_arrays()
    with _anchored_rope() as w:
        tension = []
        orig = w.post_step

        def post_step(step):
            orig(step)
            g = w.robot.grasps[0]
            if step >= 0 and g is not None:
                tension.append(np.asarray(p.getConstraintState(g.cid, physicsClientId=w.cid)[:3]))

        w.post_step = post_step
        rep, rinfo = replay_joint_trajectory(w, t, th, thd, teach["grip"], teach["stage"], every)
    return teach, rep, rinfo, np.asarray(tension)


def test_replay_follows_the_teacher_pass(passes):
    teach, rep, rinfo, _ = passes
    err = tracking_error(teach, rep)
    assert err["replay_pos_error_max_m"] < 5e-3, err
    assert rinfo["max_joint_error_rad"] < 0.01
    assert rep["grip"][:, 0].max() == 1  # the replay closed the gripper on the rope as the teacher did


def test_replay_force_equals_the_rope_tension(passes):
    _, rep, _, tension = passes
    # the last 0.5 s of the pull (held): the force on the rope along x, from the joint torques
    hold = rep["t_s"] > rep["t_s"][-1] - 0.5
    recorded = float(np.mean(rep["force_N"][hold, 0, 0]))
    measured = float(np.mean(np.linalg.norm(tension[-500:], axis=1)))
    assert measured > 2.0, f"the anchored rope carries no tension ({measured:.2f} N): the test pulls nothing"
    assert recorded == pytest.approx(measured, rel=0.2), (recorded, measured)


def test_replay_validates_shapes():
    with RopeWorld(PARAMS, seed=0, build_knot=False) as w:
        with pytest.raises(ValueError, match="theta and thetad"):
            replay_joint_trajectory(
                w, np.arange(3.0), np.zeros((3, 1, 7)), np.zeros((3, 1, 7)), np.zeros((3, 2)), np.zeros(3), 10
            )


def test_replay_refuses_a_nan_trajectory():
    th = np.zeros((3, 2, 7))
    th[1, 0, 3] = np.nan
    with RopeWorld(PARAMS, seed=0, build_knot=False) as w:
        with pytest.raises(ValueError, match="finite"):
            replay_joint_trajectory(w, np.arange(3.0), th, np.zeros((3, 2, 7)), np.zeros((3, 2)), np.zeros(3), 10)
