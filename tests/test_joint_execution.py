"""Joint-space execution of task-space impedance plans on the Pandas (paper 001, Sec. VI-D).

Checked against facts independent of :mod:`lfd.sim.joint_execution`: PyBullet
forward kinematics (``resetJointState`` + ``getLinkState``), finite-difference
Jacobians of it, the limits written in ``panda.urdf``, PyBullet's own per-step
IK (``calculateInverseKinematics``) and :func:`lfd.impedance.joint_torque`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pybullet as p
import pybullet_data
import pytest

from lfd.control.laws import joint_torque
from lfd.control.plan import ControllerPlan
from lfd.sim.joint_execution import (
    DEFAULT_KP_PD,
    DEFAULT_KV_PD,
    DEFAULT_ROT_KP,
    DEFAULT_ROT_KV,
    execute_joint_plan,
    joint_limits,
    joint_plan,
    joint_trajectory,
)
from lfd.sim.pybullet_util import connect, min_jerk
from lfd.sim.robot import PandaArms, PandaTaskSpace
from lfd.sim.world import World

DT_PLAN = 0.01
BASES = [[0.5, -0.6, 0.0], [-0.5, -0.6, 0.0]]
STARTS = [[0.5, 0.0, 0.1], [-0.45, 0.0, 0.15]]


class BareWorld(World):
    """Two Pandas (task-space wrapper, as in the rope world) and nothing else."""

    kind = "bare"

    def __init__(self, n_arms: int = 2):
        self.dt = 1e-3
        self.cid = connect(self.dt, 20)
        self.robot = PandaTaskSpace(self.cid, BASES[:n_arms], [np.pi / 2] * n_arms, STARTS[:n_arms], self.dt)


@pytest.fixture
def world():
    w = BareWorld()
    yield w
    w.close()


def fk(arms: PandaArms, k: int, q) -> np.ndarray:
    """Independent FK: set the joints in the simulator and read the fingertip link frame."""
    for j in range(7):
        p.resetJointState(arms.ids[k], j, float(q[j]), 0.0, physicsClientId=arms.cid)
    return np.asarray(
        p.getLinkState(arms.ids[k], arms.EE_LINK, computeForwardKinematics=True, physicsClientId=arms.cid)[4]
    )


def fd_jacobian(arms: PandaArms, k: int, q, h: float = 1e-3) -> np.ndarray:
    """Central finite differences of FK (3, 7). PyBullet returns link states in float32 (~1e-7 m), so
    h = 1e-3 rad: truncation ~h^2 |x'''| ~ 1e-7, rounding ~1e-7 / h = 1e-4 m/rad."""
    q = np.asarray(q, float)
    return np.stack([(fk(arms, k, q + h * e) - fk(arms, k, q - h * e)) / (2 * h) for e in np.eye(7)], 1)


def fk_rot(arms: PandaArms, k: int, q) -> np.ndarray:
    """Independent FK of the fingertip frame's orientation (3, 3) (simulator link state)."""
    for j in range(7):
        p.resetJointState(arms.ids[k], j, float(q[j]), 0.0, physicsClientId=arms.cid)
    quat = p.getLinkState(arms.ids[k], arms.EE_LINK, computeForwardKinematics=True, physicsClientId=arms.cid)[5]
    return np.asarray(p.getMatrixFromQuaternion(quat)).reshape(3, 3)


def fd_angular_jacobian(arms: PandaArms, k: int, q, h: float = 1e-3) -> np.ndarray:
    """Angular velocity per joint rate (3, 7) by central differences: vee(log(R(q+h) R(q-h)^T)) / 2h."""
    from scipy.spatial.transform import Rotation

    q = np.asarray(q, float)
    cols = [
        Rotation.from_matrix(fk_rot(arms, k, q + h * e) @ fk_rot(arms, k, q - h * e).T).as_rotvec() / (2 * h)
        for e in np.eye(7)
    ]
    return np.stack(cols, 1)


def reach_path(world: World, T_s: float = 1.0, offset=(0.15, 0.1, 0.1)):
    x0, _ = world.robot.ee_pose()
    t = np.arange(0.0, T_s + 1e-9, DT_PLAN)
    pos = np.stack(
        [min_jerk(t, 0.0, T_s, x0[k], x0[k] + np.asarray(offset) * (1, 1, 1 - k)) for k in range(x0.shape[0])], 1
    )
    quat = np.broadcast_to(world.robot.quat_des[None], (t.size,) + world.robot.quat_des.shape)
    return t, pos, quat


def per_step_pybullet_ik(arms: PandaArms, pos, quat, q_start) -> np.ndarray:
    """Unsmoothed reference: PyBullet's IK per step, seeded from the previous solution."""
    out = np.empty((pos.shape[0], arms.n_arms, 7))
    for k in range(arms.n_arms):
        q = q_start[k]
        for i in range(pos.shape[0]):
            fk(arms, k, q)  # seed = previous solution
            q = arms.inverse_kinematics(k, pos[i, k], quat[i, k], iters=100)
            out[i, k] = q
    return out


def max_joint_acc(theta, dt=DT_PLAN) -> float:
    return float(np.abs(np.diff(theta, 2, axis=0)).max() / dt**2)


# ----------------------------------------------------------------------------------------------
def test_joint_limits_match_urdf(world):
    root = ET.parse(pybullet_data.getDataPath() + "/franka_panda/panda.urdf").getroot()
    lim = {j.get("name"): j.find("limit") for j in root.iter("joint")}
    lo = [float(lim[f"panda_joint{i}"].get("lower")) for i in range(1, 8)]
    hi = [float(lim[f"panda_joint{i}"].get("upper")) for i in range(1, 8)]
    got_lo, got_hi = joint_limits(world.robot.arms)
    np.testing.assert_allclose(got_lo, lo, atol=1e-9)
    np.testing.assert_allclose(got_hi, hi, atol=1e-9)


def test_joint_trajectory_straight_line_fk_limits_smooth(world):
    arms = world.robot.arms
    t, pos, quat = reach_path(world)
    q0, qd0 = arms.joint_state()
    theta = joint_trajectory(arms, pos, quat, t, q0)
    # the simulator state is untouched by the optimisation
    q1, qd1 = arms.joint_state()
    np.testing.assert_array_equal(q1, q0)
    np.testing.assert_array_equal(qd1, qd0)
    assert theta.shape == (t.size, 2, 7)
    err = np.array([[np.linalg.norm(fk(arms, k, theta[i, k]) - pos[i, k]) for k in range(2)] for i in range(t.size)])
    assert err.max() < 2e-3
    lo, hi = joint_limits(arms)
    assert np.all(theta >= lo) and np.all(theta <= hi)
    np.testing.assert_allclose(theta[0], q0, atol=1e-3)  # starts where the robot is
    # smooth: no more joint acceleration than an independent per-step IK needs on this clean path
    ref = per_step_pybullet_ik(arms, pos, quat, q0)
    assert max_joint_acc(theta) < 1.25 * max_joint_acc(ref)


def test_joint_trajectory_smooths_jittery_targets(world):
    arms = world.robot.arms
    t, pos, quat = reach_path(world)
    pos = pos + 3e-4 * np.random.default_rng(0).standard_normal(pos.shape)  # 0.3 mm white jitter
    q0, _ = arms.joint_state()
    theta, info = joint_trajectory(arms, pos, quat, t, q0, return_info=True)
    err = np.array([[np.linalg.norm(fk(arms, k, theta[i, k]) - pos[i, k]) for k in range(2)] for i in range(t.size)])
    assert err.max() < 2e-3
    np.testing.assert_allclose(info["fk_error_m"], err, atol=1e-6)
    ref = per_step_pybullet_ik(arms, pos, quat, q0)  # follows the jitter: ~100 rad/s^2
    assert max_joint_acc(theta) < 0.1 * max_joint_acc(ref)


def test_joint_limit_avoidance_moves_off_a_limit(world):
    """Start 0.05 rad from joint 7's upper limit with a position-only target: the null-space repulsion
    turns the wrist away (the fingertip stays put) and nothing ever leaves the URDF range."""
    arms = world.robot.arms
    lo, hi = joint_limits(arms)
    q0, _ = arms.joint_state()
    q_start = q0.copy()
    q_start[:, 6] = hi[6] - 0.05
    t = np.arange(0.0, 0.5 + 1e-9, DT_PLAN)
    target = np.stack([fk(arms, k, q_start[k]) for k in range(2)])
    pos = np.broadcast_to(target, (t.size, 2, 3))
    theta = joint_trajectory(arms, pos, None, t, q_start, limit_margin_rad=0.2)
    assert np.all(theta >= lo) and np.all(theta <= hi)
    assert np.all(hi[6] - theta[-1, :, 6] > 0.15)
    err = [np.linalg.norm(fk(arms, k, theta[i, k]) - target[k]) for i in range(t.size) for k in range(2)]
    assert max(err) < 2e-3


def test_unreachable_target_names_arm(world):
    arms = world.robot.arms
    t, pos, quat = reach_path(world, T_s=0.2)
    pos[:, 1] += np.array([3.0, 0.0, 0.0])  # 3 m away from arm 1
    q0, _ = arms.joint_state()
    with pytest.raises(ValueError, match=r"arm 1 at t=0\.000 s is unreachable"):
        joint_trajectory(arms, pos, quat, t, q0)


def test_joint_gains_match_finite_difference_jacobian(world):
    arms = world.robot.arms
    t, pos, quat = reach_path(world, T_s=0.5)
    T, n = pos.shape[:2]
    kp, kv = 800.0, 60.0
    plan = ControllerPlan(
        t, pos, np.gradient(pos, t, axis=0), np.zeros_like(pos), kp, kv, np.zeros((T, n), int), np.zeros(T, int)
    )
    jp = joint_plan(world, plan)
    assert jp.max_fk_error_m < 2e-3
    np.testing.assert_allclose(jp.thetad, np.gradient(jp.theta, t, axis=0))
    for i in (0, T // 2, T - 1):
        for k in range(n):
            J = fd_jacobian(arms, k, jp.theta[i, k])
            Jw = fd_angular_jacobian(arms, k, jp.theta[i, k])
            # the paper's 6-DOF gains: positions (the plan's) and orientations (the robot's hold)
            np.testing.assert_allclose(
                jp.Kp_theta[i, k], kp * J.T @ J + DEFAULT_ROT_KP * Jw.T @ Jw + np.diag(DEFAULT_KP_PD), atol=0.2
            )
            np.testing.assert_allclose(
                jp.Kv_theta[i, k], kv * J.T @ J + DEFAULT_ROT_KV * Jw.T @ Jw + np.diag(DEFAULT_KV_PD), atol=0.02
            )
    # rot_kp = 0: positions only
    jp0 = joint_plan(world, plan, rot_kp=0.0, rot_kv=0.0)
    J = fd_jacobian(arms, 0, jp0.theta[0, 0])
    np.testing.assert_allclose(jp0.Kp_theta[0, 0], kp * J.T @ J + np.diag(DEFAULT_KP_PD), atol=0.2)
    with pytest.raises(ValueError, match="rot_kp"):
        joint_plan(world, plan, rot_kp=-1.0)
    # the orientation hold of the teachers' task-space controller, critically damped for 0.05 kg m^2
    assert DEFAULT_ROT_KP == 30.0 and DEFAULT_ROT_KV == pytest.approx(2 * np.sqrt(30.0 * 0.05))
    # 1 % of libfranka's joint impedance example gains
    np.testing.assert_allclose(DEFAULT_KP_PD, [6, 6, 6, 6, 2.5, 1.5, 0.5])
    np.testing.assert_allclose(DEFAULT_KV_PD, [0.5, 0.5, 0.5, 0.5, 0.3, 0.25, 0.15])


def test_hold_with_pd_only_drifts_little(world):
    """Zero task gains and force: only Kθ,pd and gravity compensation hold the arms."""
    x0, _ = world.robot.ee_pose()
    t = np.arange(0.0, 1.0 + 1e-9, DT_PLAN)
    T = t.size
    z = np.zeros((T, 2, 3))
    plan = ControllerPlan(t, np.broadcast_to(x0, (T, 2, 3)), z, z, 0.0, 0.0, np.zeros((T, 2), int), np.zeros(T, int))
    ch, info = execute_joint_plan(world, plan, settle_after_s=0.0)  # the plan alone, no post-plan hold
    assert (
        set(info) == {"steps", "plan_steps", "hold_steps", "wall_s", "steps_per_s", "unreachable", "max_fk_error_m"}
        and info["steps"] == 1001
    )
    assert info["unreachable"] == 0.0 and info["max_fk_error_m"] < 1e-3
    assert np.linalg.norm(ch["pos_m"] - x0, axis=-1).max() < 1e-4
    # without gravity compensation the same low gains let the arms sag by decimetres
    w2 = BareWorld()
    try:
        w2.robot.arms.gravity = lambda k, q: np.zeros(7)
        ch2, _ = execute_joint_plan(w2, plan)
        assert np.linalg.norm(ch2["pos_m"][-1] - x0, axis=-1).min() > 0.05
    finally:
        w2.close()


def test_applied_torque_is_the_sec_vi_d_law(world, monkeypatch):
    """Every step applies Kθp(θ_t − θ) + Kθv(θ̇_t − θ̇) + J(θ)ᵀū with J at the observed θ."""
    arms = world.robot.arms
    t, pos, quat = reach_path(world, T_s=0.2)
    T = t.size
    force = np.broadcast_to([1.0, -2.0, 3.0], pos.shape)
    plan = ControllerPlan(
        t, pos, np.gradient(pos, t, axis=0), force, 500.0, 40.0, np.zeros((T, 2), int), np.zeros(T, int)
    )
    jp = joint_plan(world, plan)
    calls = []
    step = arms.step

    def spy(q_des, qd_des, u_ff, Kp, Kv, step_sim=True):
        q, qd = arms.joint_state()
        J = np.stack([arms.jacobian(k, q[k])[:3] for k in range(2)])
        step(q_des, qd_des, u_ff, Kp, Kv, step_sim)
        calls.append((q, qd, J, np.array(q_des), np.array(qd_des), np.array(Kp), np.array(Kv), arms.last_tau.copy()))

    monkeypatch.setattr(arms, "step", spy)
    execute_joint_plan(world, plan, jplan=jp, settle_after_s=0.0)  # the plan alone, no post-plan hold
    assert len(calls) == 201
    P = plan.sample(np.arange(201) * world.dt)
    for i in (0, 57, 200):  # plan sample i/10 (+ interpolation at 57)
        q, qd, J, th, thd, Kp, Kv, tau = calls[i]
        f = P.force_N[i]
        ref = joint_torque(q, qd, theta_ref=th, thetad_ref=thd, kp_theta=Kp, kv_theta=Kv, jacobian=J, u_ref=f)
        np.testing.assert_allclose(tau, ref, rtol=1e-9, atol=1e-9)
    # targets at plan samples are the plan's θ_t, θ̇_t and gains; between them, linear interpolation
    np.testing.assert_allclose(calls[100][3], jp.theta[10])
    np.testing.assert_allclose(calls[100][5], jp.Kp_theta[10])
    np.testing.assert_allclose(calls[57][3], 0.3 * jp.theta[5] + 0.7 * jp.theta[6], atol=1e-9)


def test_rope_panda_reach_tracks_in_joint_space():
    from lfd.sim.deformable import teacher_plan
    from lfd.sim.rope import RopeWorld

    with RopeWorld({"mode": "panda", "settle_s": 0.2}, seed=0) as w:
        plan = teacher_plan("rope", w, 0)
        plan = plan.sample(np.arange(0.0, 1.0 + 1e-9, DT_PLAN))  # the reach (stiff, position-driven)
        x0, _ = w.robot.ee_pose()
        ch, info = execute_joint_plan(w, plan, settle_after_s=0.0)  # the plan alone, no post-plan hold
        assert info["steps"] == 1001
        assert set(ch) == {"t_s", "pos_m", "quat_xyzw", "force_N", "torque_Nm", "stage", "grip"}
        ref = plan.sample(ch["t_s"]).pos_m
        err = np.linalg.norm(ch["pos_m"] - ref, axis=-1)
        assert np.linalg.norm(plan.pos_m[-1] - x0, axis=-1).min() > 0.05  # it really moved
        assert err.max() < 0.01
        _, qd = w.robot.arms.joint_state()
        assert np.all(np.isfinite(ch["pos_m"])) and np.abs(qd).max() < 2.0  # stable, no runaway


def test_joint_space_needs_panda():
    from lfd.sim import deformable
    from lfd.sim.rope import RopeWorld

    with RopeWorld({"settle_s": 0.0}, seed=0) as w:  # floating grippers
        t = np.array([0.0, 0.01])
        pos, _ = w.robot.ee_pose()
        z = np.zeros((2, 2, 3))
        plan = ControllerPlan(t, np.stack([pos, pos]), z, z, 100.0, 10.0, np.zeros((2, 2), int), np.zeros(2, int))
        with pytest.raises(ValueError, match="mode: panda"):
            execute_joint_plan(w, plan)
    with pytest.raises(ValueError, match="mode: panda"):
        deformable.run_episode("rope", {}, 0, plan, joint_space=True)
    with pytest.raises(ValueError, match="mode: panda"):
        deformable.run_episode("whiteboard", {}, 0, plan, joint_space=True)


@pytest.mark.slow
def test_rope_run_episode_joint_space_tightens():
    from lfd.sim import deformable

    params = {"mode": "panda"}
    with deformable.make_world("rope", params, 0) as w:
        plan = deformable.teacher_plan("rope", w, 0)
    out = deformable.run_episode("rope", params, 0, plan, joint_space=True)
    assert out["loop_diameter_m"] < 0.5 * out["initial_loop_diameter_m"]


def _wipe_tilts(rot_kp: float) -> np.ndarray:
    """Eraser tilt (deg) every 10 ms while a Panda replays the whiteboard teacher's wipe kinematically
    (its positions with the default gains, no pressing force) in joint space."""
    from dataclasses import replace

    from lfd.sim.whiteboard import WhiteboardWorld, whiteboard_teacher_plan

    with WhiteboardWorld({"mode": "panda"}, seed=0) as w:
        plan = whiteboard_teacher_plan(w, 0)
        kp = w.params["default_Kp_N_m"]
        plan = replace(
            plan,
            force_N=np.zeros_like(plan.force_N),
            Kp=np.full_like(plan.Kp, 0.0) + kp * np.eye(3),
            Kv=np.zeros_like(plan.Kv) + w.params["default_Kv_N_s_m"] * np.eye(3),
        )
        tilts = []
        post = w.post_step

        def spy(i):
            post(i)
            if i % 10 == 0 and plan.stage[min(np.searchsorted(plan.t_s, i * w.dt), plan.t_s.size - 1)] == 1:
                _, q = p.getBasePositionAndOrientation(w.eraser, physicsClientId=w.cid)
                R = np.asarray(p.getMatrixFromQuaternion(q)).reshape(3, 3)
                tilts.append(np.degrees(np.arccos(min(abs(R[2, 2]), 1.0))))  # box axis vs vertical

        w.post_step = spy
        execute_joint_plan(w, plan, rot_kp=rot_kp, rot_kv=DEFAULT_ROT_KV if rot_kp else 0.0)
    return np.asarray(tilts)


def test_held_eraser_stays_flat_under_the_orientation_block():
    """Sec. VI-C's gains cover orientations: with the robot's orientation hold in Kθ a wiped eraser
    stays within a few degrees of flat; with positions only (the 1 % PD gains hold the wrist) friction
    tips it over by several degrees, the failure this block removes."""
    flat = _wipe_tilts(DEFAULT_ROT_KP)
    loose = _wipe_tilts(0.0)
    assert flat.size > 100
    assert np.median(flat) < 2.0 and flat.max() < 8.0, (np.median(flat), flat.max())
    # without the block the hand tips clearly more (start pose within the joint limits: median 3.3 deg, max 7.5)
    assert np.median(loose) > 2 * np.median(flat) and loose.max() > flat.max(), (np.median(loose), loose.max())
