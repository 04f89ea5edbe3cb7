"""The scenes and execution of paper 001's studies: physical facts, not method results.

* Longer test ropes keep the demo rope's end layout and carry their extra length in the knot's
  loop, so tightening needs the arms to move further apart (paper 001, Sec. VII); the camera sees
  the whole rope at every length of the sweeps.
* The whiteboard teacher follows one wiping pattern on every board (same passes, placed by hand).
* The paper's execution: a study cell runs on the Pandas in joint space, and the recorded force
  comes from the joint torques with the arm's own dynamics taken out.
"""

from __future__ import annotations

import numpy as np
import pytest

from lfd.sim.rope import RopeWorld, crossings_xy, overhand_knot_curve

DEMO_L = 1.3


#: the paper study of each deformable task
PAPER_STUDY = dict(rope="rope_tighten", pipe="rope_pipe", towel="towel_flatten", whiteboard="whiteboard_erase")


def _loop_length(nodes):
    cr = crossings_xy(nodes)
    i0, i1 = min(i for i, _ in cr), max(j for _, j in cr) + 1
    return float(np.linalg.norm(np.diff(nodes[i0 : i1 + 1], axis=0), axis=1).sum())


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("length", [1.6, 2.0, 2.5])
def test_longer_rope_keeps_the_end_layout_and_puts_the_extra_length_in_the_loop(seed, length):
    kw = dict(scale_m=0.03, height_m=0.012, segment_m=0.02, layout_length_m=DEMO_L)
    demo = overhand_knot_curve(DEMO_L, rng=np.random.default_rng(seed), **kw)
    test = overhand_knot_curve(length, rng=np.random.default_rng(seed), **kw)
    seg = lambda n: np.linalg.norm(np.diff(n, axis=0), axis=1).sum()  # noqa: E731
    assert seg(test) == pytest.approx(length, abs=0.03)
    # the ends lie where the demo rope's lie (within one segment)
    assert np.linalg.norm(test[0] - demo[0]) < 0.02 and np.linalg.norm(test[-1] - demo[-1]) < 0.02
    assert np.linalg.norm(test[-1] - test[0]) == pytest.approx(np.linalg.norm(demo[-1] - demo[0]), abs=0.02)
    # the extra length is in the knot: its loop (first to last crossing) is longer by most of it
    extra = length - DEMO_L
    assert _loop_length(test) - _loop_length(demo) > 0.5 * extra


def test_demo_rope_is_unchanged_by_the_layout_rule():
    rng = lambda: np.random.default_rng(3)  # noqa: E731
    a = overhand_knot_curve(DEMO_L, 0.03, 0.012, rng(), 0.02)
    b = overhand_knot_curve(DEMO_L, 0.03, 0.012, rng(), 0.02, layout_length_m=DEMO_L)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("length", [1.2, 2.0, 2.5])
def test_camera_sees_the_whole_rope(length):
    with RopeWorld({"length_m": length, "mode": "floating", "settle_s": 0.2}, seed=1) as w:
        nodes = w.nodes()
        cloud = w.cloud()
    from scipy.spatial import cKDTree

    d, _ = cKDTree(cloud[:, :2]).query(nodes[:, :2])
    assert d.max() < 0.015, f"rope node {int(d.argmax())} of {len(nodes)} is {d.max():.3f} m from the cloud"


def test_whiteboard_teacher_follows_one_pattern():
    from lfd.sim.params import BOARD_TEACHER_DEFAULTS
    from lfd.sim.whiteboard import WhiteboardWorld, whiteboard_teacher_plan

    passes, rel = [], []
    for seed in range(5):
        with WhiteboardWorld({"mode": "floating"}, seed=seed) as w:
            lo, hi = w.ink_bbox()
            plan = whiteboard_teacher_plan(w, seed)
        passes.append(plan.meta["n_passes"])
        rel.append(np.asarray(plan.meta["pass_y_m"]) - (lo[1] + hi[1]) / 2)
    assert len(set(passes)) == 1, passes
    rel = np.array(rel)
    # passes agree across boards to within the hand's placement (3 sigma of offset_m)
    assert np.ptp(rel, axis=0).max() < 6 * BOARD_TEACHER_DEFAULTS["offset_m"]


def test_study_cell_runs_in_joint_space_on_the_arms():
    from lfd.sim.deformable import make_world, run_episode, teacher_plan
    from lfd.sim.robot import PandaArms

    params = {"mode": "panda"}
    with make_world("whiteboard", params, 0) as w:
        plan = teacher_plan("whiteboard", w, 0)
        assert isinstance(w.robot.arms, PandaArms)
    res = run_episode("whiteboard", params, 0, plan)
    assert res["joint_space"] == 1.0
    assert res["erased_fraction"] > 0.3
    # the plan's reach is a cell metric: reached (not refused), within the IK tolerance
    assert res["unreachable"] == 0.0 and 0.0 <= res["max_fk_error_m"] < 0.02


def test_studies_default_to_the_pandas():
    from hydra import compose, initialize_config_dir

    from lfd.config import CONF_DIR, register_configs

    register_configs()
    for task in ("rope", "pipe", "towel", "whiteboard"):
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            cfg = compose(
                "config",
                overrides=[
                    f"task={task}",
                    f"study={PAPER_STUDY[task]}",
                    "method=ours",
                ],
            )
        assert cfg.task.params.mode == "panda", task


def test_panda_force_estimate_takes_out_the_arm_dynamics():
    """The force recorded on the Pandas is the force on the eraser (the board's normal force minus the
    eraser's weight), not the torque spent accelerating the arm's links."""
    from lfd.sim.deformable import make_world, teacher_plan
    from lfd.sim.world import execute_plan

    with make_world("whiteboard", {"mode": "panda"}, 0) as w:
        plan = teacher_plan("whiteboard", w, 0)
        fn = []
        orig = w.post_step

        def post(step):
            orig(step)
            if step % 10 == 0:
                fn.append(w.normal_force())

        w.post_step = post
        ch, _ = execute_plan(w, plan, record_every=10)
    F = ch["force_N"][:, 0]
    fn = np.asarray(fn[: len(F)])
    st = ch["stage"][: len(fn)]
    press = (st == 1) & (fn > 3.0)
    assert press.sum() > 100
    # pressing: the sensed downward force matches the board's reaction within 20 %
    ratio = np.median(-F[press, 2] / fn[press])
    assert 0.8 < ratio < 1.2, ratio
    # the reach (fast, no contact): the estimate stays near zero although the arm accelerates
    reach = (st == 0) & (fn < 1e-6)
    assert reach.sum() > 20
    assert np.percentile(np.linalg.norm(F[reach], axis=1), 90) < 2.0


def test_a_slip_on_the_pandas_is_recorded_and_released():
    """A rope pulled out of a Panda's fingers is a recorded slip (not a crash), as with the floating hands."""
    import pybullet as p

    with RopeWorld({"mode": "panda", "settle_s": 0.0}, seed=0) as w:
        pos, _ = w.robot.ee_pose()
        body, link, local = w.grasp_target(0, w.nodes()[0]) or (None, None, None)
        assert body is not None
        w.robot.grasp(0, body, link, local)
        x, q = p.getBasePositionAndOrientation(body, physicsClientId=w.cid)
        p.resetBasePositionAndOrientation(body, [x[0] + 0.05, x[1], x[2]], q, physicsClientId=w.cid)
        w.handle_slips()
        assert w.robot.grasps[0] is None
        assert w.outcomes()["slipped"] == 1.0
        assert w.robot.grip_limit == w.params["grip_force_limit_N"]


def test_an_unreachable_plan_is_refused_and_the_arms_hold():
    """A plan whose target lies beyond the arms' workspace cannot be planned in joint space: the robot
    refuses it and holds its pose (a physical outcome reported as ``unreachable``, not a crash)."""
    from lfd.control.plan import ControllerPlan
    from lfd.sim.joint_execution import execute_joint_plan

    with RopeWorld({"mode": "panda", "settle_s": 0.0}, seed=0) as w:
        start, _ = w.robot.ee_pose()
        t = np.arange(0.0, 1.5, 0.01)
        r = np.clip(t / 1.2, 0.0, 1.0)
        s = (3 * r**2 - 2 * r**3)[:, None, None]
        out = np.array([[-1.0, 0.0, 0.2], [1.0, 0.0, 0.2]])  # 1 m further out than each arm's start
        pos = start[None] + s * out[None]
        vel = np.gradient(pos, t, axis=0)
        T = t.size
        Kp = np.broadcast_to(1500.0 * np.eye(3), (T, 2, 3, 3)).copy()
        Kv = np.broadcast_to(197.5 * np.eye(3), (T, 2, 3, 3)).copy()
        plan = ControllerPlan(t, pos, vel, np.zeros((T, 2, 3)), Kp, Kv, np.zeros((T, 2), int), np.zeros(T, int))
        ch, info = execute_joint_plan(w, plan)
        end, _ = w.robot.ee_pose()
    assert info["unreachable"] == 1.0 and info["max_fk_error_m"] > 0.02
    assert np.linalg.norm(end - start, axis=1).max() < 0.01  # the arms held their pose
    assert ch["pos_m"].shape[0] > 10
