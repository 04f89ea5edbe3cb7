"""Demonstrations recorded as paper 001 recorded them (Sec. VII): a teacher pass, then a stiff replay.

The paper's robot (a PR2) cannot sense the force a person applies to its arm
during kinesthetic teaching, so the authors "had the robot replay the
demonstration in an identical situation kinematically, using high position
gains to match the demonstrated trajectory and recording the resulting forces"
(Sec. VII), computing the end-effector forces "from the torques exerted at the
joints by the motors". A demonstration is therefore two passes in the same
scene:

1. **The teacher pass** (:func:`teacher_pass`). The demonstrator moves the
   arms through the task: the task's scripted teacher plan (in the object's
   frame, compliant where the task is defined by force) executed on the
   Pandas in joint space (:func:`lfd.sim.joint_execution.execute_joint_plan`).
   The arms' joint angles and velocities are logged at the recording rate.
2. **The replay pass** (:func:`replay_joint_trajectory`). The scene is rebuilt
   from the same seed, the robot parks where it parked, and the logged joint
   trajectory is tracked by stiff joint-space position control::

       τ = K_rep (θ_teach(t) − θ) + D_rep (θ̇_teach(t) − θ̇) + Jᵀ f_payload      (+ g(θ))

   with the grippers closing and opening at the teacher's times. The replay's
   end-effector poses and the forces estimated from its motor torques
   (:meth:`lfd.sim.robot.PandaArms.ee_wrench`: ``τ − g(θ) − (M θ̈ + C θ̇)``
   mapped by ``J⁺ᵀ``) are the demonstration.

Replay gains
------------
``K_rep`` = :data:`REPLAY_KP` = [3000, 3000, 3000, 2500, 2500, 2000, 2000]
N m/rad: the joint impedance that libfranka's examples set for the Panda's
internal joint position controller (``setJointImpedance`` in
``examples_common.cpp``, ``setDefaultBehavior``), the stiff joint-space
position control of the robot these worlds stand for. The damping is
critical per joint for the arm's own inertia at the robot's start pose,
``D_j = 2 sqrt(K_j M_jj(θ_0))`` (``calculateMassMatrix`` of the URDF),
:func:`replay_damping`. The paper's PR2 default joint gains are lower; the
point of the replay is that the pose follows the teacher's and the motors'
effort is what the object resists, which stiffer gains serve better.

What the recorded force is
--------------------------
The force the motors exert on the object through the fingers, estimated from
the joint torques with the arm's gravity and inertial terms taken out (the
PR2's method). A grasp of a rope end is a point-to-point constraint; the
grasped point is held where the fingers closed on it (no snap), so closing a
gripper does not enter the record as an impulse.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from lfd.control.plan import ControllerPlan
from lfd.sim.joint_execution import execute_joint_plan, joint_step, panda_arms_of
from lfd.sim.world import Recorder, World

log = logging.getLogger(__name__)

__all__ = ["REPLAY_KP", "JointLog", "teacher_pass", "replay_joint_trajectory", "replay_damping", "tracking_error"]

#: Stiff joint impedance of the Panda's internal position controller (libfranka examples'
#: ``setJointImpedance``), N m/rad.
REPLAY_KP = np.array([3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0])


@dataclass
class JointLog:
    """Joint angles and velocities of the arms sampled during a pass.

    Attributes
    ----------
    t_s : ndarray, shape (T,)
        Sample times from the start of the pass, s.
    theta : ndarray, shape (T, n_arms, 7)
        Joint angles, rad.
    thetad : ndarray, shape (T, n_arms, 7)
        Joint velocities, rad/s.
    """

    t_s: list = field(default_factory=list)
    theta: list = field(default_factory=list)
    thetad: list = field(default_factory=list)

    def as_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.asarray(self.t_s, float), np.asarray(self.theta, float), np.asarray(self.thetad, float)


class _LoggingWorld:
    """Log the arms' joint state every ``every`` physics steps of a pass (wraps ``world.post_step``)."""

    def __init__(self, world: World, every: int, log_: JointLog):
        self.world, self.every, self.log = world, int(every), log_
        self.arms = panda_arms_of(world)
        self._orig = world.post_step

    def __enter__(self):
        def post_step(step: int) -> None:
            self._orig(step)
            if step >= 0 and step % self.every == 0:
                q, qd = self.arms.joint_state()
                self.log.t_s.append(step * self.world.dt)
                self.log.theta.append(q)
                self.log.thetad.append(qd)

        self.world.post_step = post_step  # instance attribute shadows the method for this pass only
        return self

    def __exit__(self, *exc):
        del self.world.post_step


def teacher_pass(
    world: World, plan: ControllerPlan, record_every: int, settle_after_s: float | None = None
) -> tuple[dict, dict, JointLog]:
    """Run the demonstrator's plan on ``world``'s Pandas and log the joint trajectory it produced.

    Parameters
    ----------
    world : World
        A freshly built (and parked) world in ``mode: panda``.
    plan : ControllerPlan
        The teacher's plan (its gains are the demonstrator's compliance).
    record_every : int
        Record (and log the joints) every this many physics steps.
    settle_after_s : float, optional
        How long the last setpoint is held after the plan, s (default: the executor's, ``COMMON``).
        The hold is recorded and logged, so the replay replays it too.

    Returns
    -------
    channels : dict
        The teacher pass's recorded channels (:class:`lfd.sim.world.Recorder`).
    info : dict
        :func:`lfd.sim.joint_execution.execute_joint_plan`'s info.
    joints : JointLog
        Joint angles and velocities at the recorded samples.
    """
    jl = JointLog()
    with _LoggingWorld(world, record_every, jl):
        kw = {} if settle_after_s is None else {"settle_after_s": settle_after_s}
        ch, info = execute_joint_plan(world, plan, record_every=record_every, **kw)
    return ch, info, jl


def replay_damping(world: World, kp=REPLAY_KP) -> np.ndarray:
    """Critical joint damping ``2 sqrt(K_j M_jj(θ))`` (n_arms, 7) N m s/rad at the arms' current angles."""
    arms = panda_arms_of(world)
    q, _ = arms.joint_state()
    out = np.empty((arms.n_arms, 7))
    for k, b in enumerate(arms.ids):
        fingers = [p.getJointState(b, j, physicsClientId=arms.cid)[0] for j in (9, 10)]
        M = np.asarray(p.calculateMassMatrix(b, list(map(float, q[k])) + fingers, physicsClientId=arms.cid))[:7, :7]
        out[k] = 2.0 * np.sqrt(np.asarray(kp, float) * np.diag(M))
    return out


def replay_joint_trajectory(
    world: World, t_s, theta, thetad, grip, stage, record_every: int, kp=REPLAY_KP, kv=None
) -> tuple[dict, dict]:
    """Track a logged joint trajectory with stiff joint position control and record the demo channels.

    Parameters
    ----------
    world : World
        The teacher pass's scene rebuilt from the same seed (and parked the same way), ``mode: panda``.
    t_s : ndarray, shape (T,)
        Sample times of the logged trajectory from the start of the pass, s (strictly increasing).
    theta, thetad : ndarray, shape (T, n_arms, 7)
        Joint angles (rad) and velocities (rad/s) to track; linearly interpolated to the physics rate.
    grip : ndarray, shape (T, n_arms), int
        Gripper commands at ``t_s`` (the teacher pass's recorded grip), applied on their edges.
    stage : ndarray, shape (T,), int
        Stage labels at ``t_s``.
    record_every : int
        Record one sample every this many physics steps.
    kp : ndarray, shape (7,)
        Joint stiffness, N m/rad (default :data:`REPLAY_KP`).
    kv : ndarray, shape (n_arms, 7), optional
        Joint damping, N m s/rad (default :func:`replay_damping`).

    Returns
    -------
    channels : dict
        ``t_s, pos_m, quat_xyzw, force_N, torque_Nm, stage, grip`` of the replay.
    info : dict
        ``steps``, ``wall_s``, ``steps_per_s``, ``max_joint_error_rad`` (largest |θ_teach − θ| over the
        replay, at the physics rate).
    """
    arms = panda_arms_of(world)
    t_s = np.asarray(t_s, float)
    theta = np.asarray(theta, float)
    thetad = np.asarray(thetad, float)
    n = arms.n_arms
    T = t_s.size
    if theta.shape != (T, n, 7) or thetad.shape != (T, n, 7):
        raise ValueError(f"theta and thetad must have shape ({T}, {n}, 7), got {theta.shape}, {thetad.shape}")
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(thetad)) and np.all(np.isfinite(t_s))):
        raise ValueError("t_s, theta and thetad must be finite (a NaN in the logged teacher pass): re-record the demo")
    if T < 2 or np.any(np.diff(t_s) <= 0):
        raise ValueError("t_s must be strictly increasing with at least 2 samples")
    grip = np.asarray(grip, int).reshape(T, n)
    stage = np.asarray(stage, int).reshape(T)
    kp = np.broadcast_to(np.asarray(kp, float), (n, 7))
    kv = replay_damping(world, kp[0]) if kv is None else np.broadcast_to(np.asarray(kv, float), (n, 7))
    Kp = np.stack([np.diag(k) for k in kp])
    Kv = np.stack([np.diag(k) for k in kv])
    n_steps = int(round((t_s[-1] - t_s[0]) / world.dt)) + 1
    t_sim = t_s[0] + np.arange(n_steps) * world.dt
    i0 = np.clip(np.searchsorted(t_s, t_sim, side="right") - 1, 0, T - 2)
    w = np.clip((t_sim - t_s[i0]) / (t_s[i0 + 1] - t_s[i0]), 0.0, 1.0)
    # grip and stage are held from their samples (zero-order hold), as the teacher pass commanded them
    i_hold = np.clip(np.searchsorted(t_s, t_sim + 1e-9, side="right") - 1, 0, T - 1)
    recorder = Recorder(world)
    u_ff = np.zeros((n, 7))
    no_force = np.zeros((n, 3))
    max_err = 0.0
    t0 = time.perf_counter()
    for i in range(n_steps):
        recorder.update_grips(grip[i_hold[i]], t_sim[i])
        a = i0[i]
        th = (1.0 - w[i]) * theta[a] + w[i] * theta[a + 1]
        thd = (1.0 - w[i]) * thetad[a] + w[i] * thetad[a + 1]
        q, _ = arms.joint_state()
        max_err = max(max_err, float(np.abs(th - q).max()))
        joint_step(world, arms, i, th, thd, no_force, Kp, Kv, u_ff)  # no commanded force: position control
        if i % record_every == 0:
            recorder.sample(t_sim[i] - t_s[0], stage[i_hold[i]])
    world.check()
    wall = time.perf_counter() - t0
    return recorder.channels(), {
        "steps": n_steps,
        "wall_s": wall,
        "steps_per_s": n_steps / max(wall, 1e-9),
        "max_joint_error_rad": max_err,
    }


def tracking_error(teacher: dict, replay: dict) -> dict[str, float]:
    """How closely a replay followed its teacher pass: end-effector position errors at common samples, m.

    Returns ``replay_pos_error_max_m`` and ``replay_pos_error_rms_m`` over the samples both passes
    recorded (the shorter length), every arm.
    """
    a = np.asarray(teacher["pos_m"], float)
    b = np.asarray(replay["pos_m"], float)
    m = min(a.shape[0], b.shape[0])
    e = np.linalg.norm(a[:m] - b[:m], axis=-1)
    return {"replay_pos_error_max_m": float(e.max()), "replay_pos_error_rms_m": float(np.sqrt(np.mean(e**2)))}
