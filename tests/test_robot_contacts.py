"""The Panda's fingers stand on the table, a missed grasp is its own outcome, and outcomes are timed and
measured as an executed plan defines them.

Independent facts:

* a rigid finger pressed onto a rigid table stays on its top surface, up to the contact's own
  compliance (the URDF's finger contact stiffness, 30 kN/m: about 1 mm under the ~60 N of the default
  stiffness pressing 4 cm into the table);
* fingers that close with no object between their pads hold nothing: that is a missed grasp, and
  nothing can slip out of an empty hand;
* the time of a slip is a property of the plan (when it pulls), not of how long the world settled
  before the plan started;
* a critically damped hand at the robot's default gains (1500 N/m on 6.5 kg, ω = 15.2 rad/s) comes
  within 2 % of a step in its setpoint after 5.8 / ω = 0.38 s, so after the 0.5 s post-plan hold it
  stands at the plan's last setpoint.
"""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from lfd.control.plan import ControllerPlan
from lfd.sim.params import COMMON, DEFAULT_KP_N_M, DEFAULT_KV_N_S_M, GRIP_SLIP_FORCE_N
from lfd.sim.pybullet_util import min_jerk
from lfd.sim.robot import PandaArms
from lfd.sim.rope import RopeWorld
from lfd.sim.world import execute_plan

#: the fingers' contact margin: the URDF's finger contact stiffness gives ~1 mm under the press below
CONTACT_MARGIN_M = 0.002


def _const_plan(t, pos, grip, kp=DEFAULT_KP_N_M, kv=DEFAULT_KV_N_S_M):
    n = pos.shape[1]
    Kp = np.broadcast_to(kp * np.eye(3), (t.size, n, 3, 3)).copy()
    Kv = np.broadcast_to(kv * np.eye(3), (t.size, n, 3, 3)).copy()
    return ControllerPlan(t, pos, np.gradient(pos, t, axis=0), np.zeros_like(pos), Kp, Kv, grip, np.zeros(t.size, int))


def test_panda_fingertips_pressed_below_the_table_stay_on_its_top():
    """Rope world, panda mode: the fingertip centre commanded 3 cm below the table top (z = 0) at the
    default stiffness; the fingers land on the table and stay on its top surface."""
    with RopeWorld({"mode": "panda", "length_m": 1.6, "settle_s": 0.1}, seed=0) as w:
        r = w.robot
        x0, _ = r.ee_pose()
        above = x0[0] - [0.0, 0.08, 0.0]  # beside the rope end, over the bare table
        goal = above * [1.0, 1.0, 0.0] - [0.0, 0.0, 0.03]
        t = np.arange(0.0, 1.5 + 1e-9, 0.01)
        pos = np.repeat(x0[None], t.size, axis=0)
        # move over, then straight down (a finger dragged while pressed would tip the hand over it)
        pos[:, 0] = np.where(
            (t < 0.4)[:, None], min_jerk(t, 0.0, 0.4, x0[0], above), min_jerk(t, 0.4, 0.9, above, goal)
        )
        lowest = {"landing": np.inf, "pressed": np.inf}
        cps = []
        plan = _const_plan(t, pos, np.zeros((t.size, 2), int))
        n_steps = int(round(plan.duration_s / w.dt)) + 1
        P = plan.sample(np.arange(n_steps) * w.dt)
        for i in range(n_steps):
            r.step(P.pos_m[i], P.vel_m_s[i], P.force_N[i], P.Kp[i], P.Kv[i])
            if i % 10 == 0:
                cps = p.getContactPoints(r.ids[0], w.table, physicsClientId=w.cid)
                phase = "pressed" if i * w.dt >= 1.0 else "landing"
                lowest[phase] = min([lowest[phase]] + [c[5][2] for c in cps])  # contact points on the arm
        tip, _ = r.ee_pose()
        links = {c[3] for c in cps}
    assert links and links <= set(PandaArms.HAND_LINKS), links  # the fingers (not the arm) stand on the table
    # pressed (after landing, t >= 1 s), with about 1500 N/m x 4 cm = 60 N: on the top surface, up to the contact's
    # compliance
    assert lowest["pressed"] >= -CONTACT_MARGIN_M, f"a finger {1e3 * -lowest['pressed']:.1f} mm into the table"
    # landing at ~0.3 m/s, the soft contact (30 kN/m under the arm's 6.5 kg) gives way by about
    # v sqrt(m / k) = 4 mm before it stops the hand; never through the table (3.8 cm without contacts)
    assert lowest["landing"] >= -0.01, lowest
    assert tip[0, 2] > 0.0  # the fingertip centre sits above the table top (the pads reach below it)


def _floating_rope(settle_s=0.1):
    return RopeWorld({"length_m": 1.3, "settle_s": settle_s}, seed=0, build_knot=False)


@pytest.mark.parametrize(
    "offset, held",
    [
        ((0.0, 0.10, 0.0), False),  # 10 cm beside the end: nothing within reach
        ((0.0, 0.03, 0.0), True),  # 3 cm beside it along the closing axis: inside the 80 mm jaws, swept in
        ((0.03, 0.0, 0.0), False),  # 3 cm beyond the tip along the rope: the pads (20 mm) close on air
        ((0.0, 0.0, 0.025), False),  # 2.5 cm above it: the pads (20 mm long) pass over the rope
    ],
)
def test_a_gripper_holds_what_lies_between_its_open_fingers(offset, held):
    """The Franka Hand opens 80 mm: closing 3 cm beside a rope end (across it, along the fingers'
    travel) takes the rope and centres it within the fingers' closing time, no slip; 3 cm beyond the
    end or 2.5 cm above it, the 20 mm pads close on air: a missed grasp, and an empty hand cannot slip."""
    with _floating_rope() as w:
        end = w.nodes()[-1]
        x0, _ = w.robot.ee_pose()
        goal = x0.copy()
        goal[1] = end + np.asarray(offset)
        t = np.arange(0.0, 2.0 + 1e-9, 0.01)
        pos = np.repeat(x0[None], t.size, axis=0)
        for j in range(3):
            pos[:, 1, j] = min_jerk(t, 0.0, 0.6, x0[1, j], goal[1, j])
        grip = np.zeros((t.size, 2), int)
        grip[t >= 0.8, 1] = 1  # only hand 1 closes, beside the rope end
        if held:  # after closing, the setpoint moves onto the rope: the fingers centre it
            pos[t >= 0.8, 1] = end
        execute_plan(w, _const_plan(t, pos, grip))
        o = w.outcomes()
        assert (w.robot.grasps[1] is not None) == held
        if held:
            g = w.robot.grasps[1]
            assert g.seated  # the grasped point reached the fingers
    assert o["missed_grasp"] == (0.0 if held else 1.0)
    assert o["slipped"] == 0.0 and o["slip_time_s"] == -1.0


def test_a_grasp_on_the_rope_end_is_not_missed():
    with _floating_rope() as w:
        end = w.nodes()[-1]
        x0, _ = w.robot.ee_pose()
        t = np.arange(0.0, 1.0 + 1e-9, 0.01)
        pos = np.repeat(x0[None], t.size, axis=0)
        pos[:, 1] = min_jerk(t, 0.0, 0.6, x0[1], end)
        grip = np.zeros((t.size, 2), int)
        grip[t >= 0.8, 1] = 1
        execute_plan(w, _const_plan(t, pos, grip))
        o = w.outcomes()
        assert w.robot.grasps[1] is not None
    assert o["missed_grasp"] == 0.0 and o["slipped"] == 0.0


def _yank_plan(w, t_pull_s):
    """Reach the rope end (far end fixed), grasp at 0.7 s, and at ``t_pull_s`` jump the setpoint 30 cm
    outwards: the default spring then asks 450 N, ten times the grip limit."""
    nd = w.nodes()
    end = nd[-1]
    out = (end - nd[-2]) / np.linalg.norm(end - nd[-2])  # along the rope, away from it
    x0, _ = w.robot.ee_pose()
    t = np.arange(0.0, t_pull_s + 0.5 + 1e-9, 0.01)
    pos = np.repeat(x0[None], t.size, axis=0)
    pos[:, 1] = min_jerk(t, 0.0, 0.6, x0[1], end)
    pos[t >= t_pull_s, 1] = end + 0.3 * out + [0.0, 0.0, 0.02]
    grip = np.zeros((t.size, 2), int)
    grip[t >= 0.7, 1] = 1
    return _const_plan(t, pos, grip)


@pytest.mark.parametrize("settle_s", [0.1, 0.5])
def test_slip_time_counts_from_the_plan_start(settle_s):
    """The same yank after worlds that settled 0.1 s or 0.5 s: the slip comes within 0.1 s of the yank
    in the plan's time, whatever the settle."""
    t_pull = 1.0
    with _floating_rope(settle_s) as w:
        seg0 = w.segments[0]
        x, q = p.getBasePositionAndOrientation(seg0, physicsClientId=w.cid)
        R = np.asarray(p.getMatrixFromQuaternion(q)).reshape(3, 3)
        tip0 = np.asarray(x) - R[:, 2] * w.L / 2
        fix = p.createConstraint(
            seg0, -1, -1, -1, p.JOINT_POINT2POINT, [0, 0, 0], [0, 0, -w.L / 2], tip0.tolist(), physicsClientId=w.cid
        )
        p.changeConstraint(fix, maxForce=1e4, physicsClientId=w.cid)
        execute_plan(w, _yank_plan(w, t_pull))
        o = w.outcomes()
    assert o["slipped"] == 1.0 and o["missed_grasp"] == 0.0
    assert 0.8 * GRIP_SLIP_FORCE_N <= o["slip_force_N"] <= 1.1 * GRIP_SLIP_FORCE_N
    assert t_pull <= o["slip_time_s"] <= t_pull + 0.1, o["slip_time_s"]


def test_the_plan_is_held_at_its_last_setpoint_before_the_outcome():
    """A plan whose last sample steps the setpoint 5 cm: right at the plan's end the hand is still far
    from it; after the post-plan hold (``COMMON["settle_after_s"]``) it stands there, and the recording
    runs to the end of the hold."""
    hold_s = COMMON["settle_after_s"]
    assert hold_s >= 5.8 / np.sqrt(DEFAULT_KP_N_M / 6.5)  # the 2 % settling time of the default gains
    res = {}
    for s in (0.0, None):
        with _floating_rope() as w:
            x0, _ = w.robot.ee_pose()
            t = np.arange(0.0, 0.5 + 1e-9, 0.01)
            pos = np.repeat(x0[None], t.size, axis=0)
            pos[-1, 0] += [0.05, 0.0, 0.0]
            plan = _const_plan(t, pos, np.zeros((t.size, 2), int))
            steps0 = w.robot.steps
            ch, info = execute_plan(w, plan, record_every=10, settle_after_s=s)
            x, _ = w.robot.ee_pose()
            res[s] = (float(np.linalg.norm(x[0] - pos[-1, 0])), ch, info, w.robot.steps - steps0)
    err_now, _, info0, _ = res[0.0]
    err_held, ch, info, stepped = res[None]
    assert err_now > 0.04 and err_held < 2e-3, (err_now, err_held)
    n_plan = int(round(0.5 / 1e-3)) + 1
    n_hold = int(round(hold_s / 1e-3))
    assert info0["steps"] == n_plan and info0["hold_steps"] == 0
    assert stepped == info["steps"] == n_plan + n_hold and info["hold_steps"] == n_hold
    recorded = np.arange(0, n_plan + n_hold, 10)  # every 10th physics step, plan and hold
    np.testing.assert_allclose(ch["t_s"], recorded * 1e-3, atol=1e-12)


def test_joint_space_execution_holds_and_times_from_the_plan_start():
    """On the Pandas (joint-space execution, Sec. VI-D) the plan is held for the same settle time,
    and outcome times count from the plan's start."""
    from lfd.sim.joint_execution import execute_joint_plan

    with RopeWorld({"mode": "panda", "length_m": 1.6, "settle_s": 0.1}, seed=0) as w:
        x0, _ = w.robot.ee_pose()
        t = np.arange(0.0, 0.3 + 1e-9, 0.01)
        pos = np.repeat(x0[None], t.size, axis=0)
        steps0 = w.robot.steps
        ch, info = execute_joint_plan(w, _const_plan(t, pos, np.zeros((t.size, 2), int)))
        assert w.plan_start_step == steps0
        stepped = w.robot.steps - steps0
    n_plan, n_hold = 301, int(round(COMMON["settle_after_s"] / 1e-3))
    assert stepped == info["steps"] == n_plan + n_hold and info["hold_steps"] == n_hold
    assert ch["t_s"].size == len(range(0, n_plan + n_hold, 10))


def test_negative_settle_time_is_refused():
    with _floating_rope() as w:
        x0, _ = w.robot.ee_pose()
        t = np.arange(0.0, 0.1 + 1e-9, 0.01)
        plan = _const_plan(t, np.repeat(x0[None], t.size, axis=0), np.zeros((t.size, 2), int))
        with pytest.raises(ValueError, match="settle_after_s"):
            execute_plan(w, plan, settle_after_s=-0.1)


def test_arms_built_inside_each_other_are_refused():
    """The arms collide with each other, so two Pandas whose bases stand 9 cm apart (their 20 cm
    bases overlap) are refused at once, naming what to change; 1.2 m apart they build."""
    from lfd.sim.pybullet_util import connect, disconnect
    from lfd.sim.robot import PandaTaskSpace

    cid = connect(1e-3, 20)
    try:
        with pytest.raises(ValueError, match="overlap.*bases farther apart"):
            PandaTaskSpace(
                cid, [[0.27, -0.55, 0.0], [0.36, -0.55, 0.0]], [np.pi / 2] * 2, [[0.32, 0.0, 0.1], [0.31, 0.03, 0.1]]
            )
    finally:
        disconnect(cid)
    cid = connect(1e-3, 20)
    try:
        PandaTaskSpace(
            cid, [[-0.6, -0.55, 0.0], [0.6, -0.55, 0.0]], [np.pi / 2] * 2, [[-0.5, 0.0, 0.1], [0.5, 0.0, 0.1]]
        )
    finally:
        disconnect(cid)


def test_every_robot_offers_what_a_world_needs_of_a_gripper():
    """The floating grippers, the Panda arms and the arms' task-space view each have the members a world
    uses (:class:`lfd.sim.robot.Gripper`); an object without them is not a gripper."""
    from lfd.sim.pybullet_util import connect, disconnect
    from lfd.sim.robot import FloatingGrippers, Gripper, PandaTaskSpace

    cid = connect(1e-3, 20)
    try:
        robots = [
            FloatingGrippers(cid, [[0.0, 0.0, 0.5]], 1e-3),
            PandaArms(cid, [[0.0, -1.5, 0.0]]),
            PandaTaskSpace(
                cid, [[-0.6, -0.55, 0.0], [0.6, -0.55, 0.0]], [np.pi / 2] * 2, [[-0.5, 0.0, 0.1], [0.5, 0.0, 0.1]]
            ),
        ]
        for r in robots:
            assert isinstance(r, Gripper), type(r).__name__
        assert not isinstance(object(), Gripper)
    finally:
        disconnect(cid)
