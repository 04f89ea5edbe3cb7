"""Common machinery of the PyBullet worlds: controller plans, execution, recording.

A :class:`ControllerPlan` is what both a scripted teacher and a learned policy
hand to a world: per-time-step end-effector targets, feed-forward forces,
stiffness and damping matrices and gripper open/close commands for every arm.
:func:`execute_plan` runs it on a world with the robot's shared interface
``robot.step(q_des, qd_des, u_ff, Kp, Kv)`` and records the demonstration
channels of the task's schema (positions, orientations, forces, torques,
stage), sampled every ``record_every`` physics steps.

Every execution ends the same way: after the plan's last sample the robot
holds it for ``settle_after_s`` (``COMMON`` in :mod:`lfd.sim.params`, 0.5 s;
recorded), so every method's outcome is measured on a scene at rest. Outcome
times count from the start of the executed plan (:meth:`World.begin_plan`),
not from the world's own settling; a gripper that closes on nothing is a
missed grasp (``missed_grasp``), not a slip.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np

from lfd.control.plan import ControllerPlan
from lfd.data import ChannelSpec, Schema, register_schema
from lfd.sim.params import check_params, check_ranges
from lfd.sim.pybullet_util import disconnect

log = logging.getLogger(__name__)

__all__ = [
    "ControllerPlan",
    "World",
    "Recorder",
    "execute_plan",
    "settle_steps",
    "demo_schema",
    "check_params",
    "check_ranges",
]


def demo_schema(kind: str, description: str = "") -> Schema:
    """Register and return the demo schema shared by the PyBullet tasks.

    =============  ==================  =====  =============================================
    channel        shape               unit   meaning
    =============  ==================  =====  =============================================
    ``t_s``        (T,)                s      sample times
    ``pos_m``      (T, n_arms, 3)      m      end-effector positions
    ``quat_xyzw``  (T, n_arms, 4)      -      end-effector orientations (x, y, z, w)
    ``force_N``    (T, n_arms, 3)      N      end-effector forces (from motor commands)
    ``torque_Nm``  (T, n_arms, 3)      N m    end-effector torques (from motor commands)
    ``stage``      (T,)                -      stage index within the demo (int)
    ``grip``       (T, n_arms)         -      optional: 1 while the gripper holds (int)
    ``teacher_*``  (T, n_arms, 3)      m, N   optional: positions and forces of the teacher pass of a
                                              replayed demo (:mod:`lfd.sim.replay`)
    ``cloud_m``    (P, 3)  static      m      initial scene point cloud (rendered, object only)
    =============  ==================  =====  =============================================
    """
    return register_schema(
        Schema(
            kind=kind,
            required=(
                ChannelSpec("t_s", (), "s", "sample times"),
                ChannelSpec("pos_m", (None, 3), "m", "end-effector positions"),
                ChannelSpec("quat_xyzw", (None, 4), "-", "end-effector orientations (xyzw)"),
                ChannelSpec("force_N", (None, 3), "N", "end-effector forces"),
                ChannelSpec("torque_Nm", (None, 3), "N m", "end-effector torques"),
                ChannelSpec("stage", (), "-", "stage index", dtype="int"),
            ),
            optional=(
                ChannelSpec("grip", (None,), "-", "gripper closed (1) or open (0)", dtype="int"),
                ChannelSpec("teacher_pos_m", (None, 3), "m", "end-effector positions of the teacher pass"),
                ChannelSpec("teacher_force_N", (None, 3), "N", "end-effector forces of the teacher pass"),
            ),
            static=(ChannelSpec("cloud_m", (None, 3), "m", f"initial {kind} point cloud {description}".strip()),),
        )
    )


class World:
    """Base class of the PyBullet task worlds.

    Subclasses build the scene in ``__init__`` and set ``self.cid`` (client),
    ``self.robot`` (shared controller interface), ``self.dt`` and
    ``self.kind``; they implement :meth:`grasp_target`, :meth:`check`,
    :meth:`metrics` and :meth:`cloud`, and may override :meth:`post_step`.
    """

    kind = "world"
    cid: int | None = None
    robot: Any = None
    dt: float = 1e-3
    check_every = 10
    #: the robot's step count when the executed plan started (:meth:`begin_plan`); outcome times count from it
    plan_start_step: int = 0

    def grasp_target(self, arm: int, pos: np.ndarray):
        """Return ``(body, link, local_pos)`` to grasp near ``pos`` or ``None``."""
        return None

    def grasp(self, arm: int) -> bool:
        """Close gripper ``arm``: attach what :meth:`grasp_target` finds; True if something was grasped.

        The fingers hold an object only if its grasp point lies between them when they close
        (:func:`lfd.sim.robot.between_the_jaws`: up to 4 cm off the fingertip centre along the
        closing axis, the Franka Hand's half-stroke, and within the 20 mm finger pad across it);
        the fingers then centre it (:data:`lfd.sim.robot.SEATING_S`). Outside, or with nothing
        within :meth:`grasp_target`'s reach, the gripper closes on air: nothing is attached (a
        missed grasp, recorded by the caller, see :meth:`note_missed_grasp`), so a missed grasp
        never counts as a slip.
        """
        from lfd.sim.robot import between_the_jaws, object_point

        pos, quat = self.robot.ee_pose()
        tgt = self.grasp_target(arm, pos[arm])
        if tgt is None:
            return False
        off = object_point(self.cid, *tgt) - pos[arm]
        if not between_the_jaws(off, quat[arm]):
            import pybullet as p

            R = np.asarray(p.getMatrixFromQuaternion(list(map(float, quat[arm])))).reshape(3, 3)
            o = 100 * off @ R
            log.info(
                "%s: gripper %d closed with the grasp point off by %.1f cm across the pads, %.1f cm along "
                "the closing axis, %.1f cm along the approach: not between the fingers, missed",
                self.kind,
                arm,
                o[0],
                o[1],
                o[2],
            )
            return False
        self.robot.grasp(arm, *tgt)
        return True

    def begin_plan(self) -> None:
        """Mark the start of an executed plan: outcome times (``slip_time_s``) count from here."""
        self.plan_start_step = int(getattr(self.robot, "steps", 0))

    def note_missed_grasp(self, arm: int) -> None:
        """Record that gripper ``arm`` closed without holding anything (a missed grasp, an outcome)."""
        if "missed_grasps" not in self.__dict__:
            self.missed_grasps: list[tuple[int, int]] = []
        step = int(getattr(self.robot, "steps", 0))
        self.missed_grasps.append((int(arm), step))
        log.info(
            "%s: gripper %d closed at t=%.3f s (from the plan's start) with nothing to grasp: a missed grasp",
            self.kind,
            arm,
            (step - self.plan_start_step) * self.dt,
        )

    def release(self, arm: int) -> None:
        """Open gripper ``arm``."""
        self.robot.release(arm)

    def handle_slips(self) -> None:
        """Release every grasp whose object slipped out of the fingers (a physical outcome, recorded)."""
        for arm in self.robot.slipped_arms():
            s = self.robot.slips[-1]
            log.info(
                "%s: the object slipped out of gripper %d at t=%.3f s (from the plan's start) under %.1f N "
                "(grip limit %.0f N)",
                self.kind,
                arm,
                (s.step - self.plan_start_step) * self.dt,
                s.force_N,
                self.robot.grip_limit,
            )
            self.release(arm)

    def outcomes(self) -> dict[str, float]:
        """Robot outcomes of the episode so far: slips, missed grasps and stalls (physical outcomes, not failures).

        ``slipped`` 1 if an object slipped out of a gripper (pulled out past the grip limit),
        ``slip_force_N`` the largest force at a slip (0 without), ``slip_time_s`` the first slip's
        time from the start of the executed plan (:meth:`begin_plan`; -1 without),
        ``missed_grasp`` the number of times a gripper closed without holding anything
        (:meth:`grasp`), ``stall_fraction`` the largest fraction of steps an arm spent at its force
        (torque) limit.
        """
        r = self.robot
        slips = list(getattr(r, "slips", []))
        steps = max(int(getattr(r, "steps", 0)), 1)
        sat = np.asarray(getattr(r, "saturated_steps", [0]), float)
        return {
            "slipped": float(bool(slips)),
            "slip_force_N": max([s.force_N for s in slips], default=0.0),
            "slip_time_s": (slips[0].step - self.plan_start_step) * self.dt if slips else -1.0,
            "missed_grasp": float(len(self.__dict__.get("missed_grasps", []))),
            "stall_fraction": float(sat.max() / steps) if sat.size else 0.0,
        }

    def post_step(self, step: int) -> None:
        """Called after every physics step (task-specific physics: ink wear, ...)."""

    def check(self) -> None:
        """Raise :class:`~lfd.sim.pybullet_util.SimulationDiverged` if the state is unphysical."""
        self.robot.check()

    def metrics(self) -> dict[str, float]:
        raise NotImplementedError

    def cloud(self) -> np.ndarray:
        raise NotImplementedError

    def settle(self, duration_s: float) -> None:
        """Let the scene come to rest with the robot holding its pose (not recorded)."""
        pos, _ = self.robot.ee_pose()
        zero = np.zeros_like(pos)
        kp, kv = self.hold_gains()
        for i in range(int(round(duration_s / self.dt))):
            self.robot.step(pos, zero, zero, kp, kv)
            self.handle_slips()
            self.post_step(-1)
            if i % self.check_every == 0:
                self.check()

    def hold_gains(self) -> tuple[float, float]:
        """Gains used to hold the grippers still while the scene settles (the robot's defaults)."""
        from lfd.sim.params import DEFAULT_KP_N_M, critical_damping

        m = getattr(self.robot, "mass", 1.0)
        return DEFAULT_KP_N_M, critical_damping(DEFAULT_KP_N_M, m)

    def close(self) -> None:
        disconnect(self.cid)
        self.cid = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:  # noqa: BLE001 - a finaliser must not raise
            pass


class Recorder:
    """Demo channels sampled during an execution (see :func:`demo_schema`), and the gripper edges.

    Shared by :func:`execute_plan` and :func:`lfd.sim.joint_execution.execute_joint_plan`. Made at
    the start of an executed plan, it marks that start (:meth:`World.begin_plan`).
    """

    KEYS = ("t_s", "pos_m", "quat_xyzw", "force_N", "torque_Nm", "stage", "grip")

    def __init__(self, world: "World"):
        self.world = world
        self.grip_state = np.zeros(world.robot.n_arms, int)
        self.rec: dict[str, list] = {k: [] for k in self.KEYS}
        world.begin_plan()

    def update_grips(self, grip_cmd: np.ndarray, t: float) -> None:
        """Grasp on a rising edge of ``grip_cmd`` (n_arms,), release on a falling one.

        A rising edge on a gripper that already holds its object (the eraser, held from the start)
        changes nothing; one whose :meth:`World.grasp` attaches nothing is a missed grasp
        (:meth:`World.note_missed_grasp`).
        """
        grasps = getattr(self.world.robot, "grasps", None)
        for k, g in enumerate(np.asarray(grip_cmd, int)):
            if g and not self.grip_state[k]:
                if grasps is not None and grasps[k] is not None:
                    pass  # already holding
                elif not self.world.grasp(k):
                    self.world.note_missed_grasp(k)
            elif not g and self.grip_state[k]:
                self.world.release(k)
            self.grip_state[k] = g

    def sample(self, t: float, stage: int) -> None:
        robot = self.world.robot
        pos, quat = robot.ee_pose()
        F, M = robot.ee_wrench()
        for k, v in zip(self.KEYS, (t, pos, quat, F, M, int(stage), self.grip_state.copy())):
            self.rec[k].append(v)

    def channels(self) -> dict[str, np.ndarray]:
        ch = {k: np.asarray(v) for k, v in self.rec.items()}
        ch["stage"] = ch["stage"].astype(np.int64)
        ch["grip"] = ch["grip"].astype(np.int64)
        return ch


def settle_steps(world: World, settle_after_s: float | None) -> int:
    """Physics steps of the post-plan hold: ``settle_after_s`` (default ``COMMON["settle_after_s"]``) at ``world.dt``.

    Raises ``ValueError`` for a negative or non-finite duration.
    """
    from lfd.sim.params import COMMON

    s = COMMON["settle_after_s"] if settle_after_s is None else settle_after_s
    try:
        s = float(s)
    except (TypeError, ValueError):
        raise ValueError(f"settle_after_s must be a number of seconds, got {settle_after_s!r}") from None
    if not (np.isfinite(s) and s >= 0):
        raise ValueError(f"settle_after_s must be finite and >= 0 s, got {settle_after_s!r}")
    return int(round(s / world.dt))


def execute_plan(
    world: World,
    plan: ControllerPlan,
    record_every: int = 10,
    grip_default: int | None = None,
    settle_after_s: float | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Run ``plan`` on ``world``, hold its last setpoint for ``settle_after_s``, and record the channels.

    After the plan's last sample the robot holds that sample's setpoint (its position with zero
    velocity, its gains, feed-forward force, orientation and grip) for ``settle_after_s`` (default
    ``COMMON["settle_after_s"]``, :mod:`lfd.sim.params`), the same for every method, so the scene
    comes to rest before its metrics are read. The hold is part of the recording: the channels run
    to the end of the hold (``t_s`` up to the plan's duration plus ``settle_after_s``, stage and grip
    those of the last sample).

    Parameters
    ----------
    world : World
        A freshly built world (its robot has ``plan.n_arms`` arms).
    plan : ControllerPlan
        Commands; resampled to the physics rate.
    record_every : int
        Record one sample every this many physics steps.
    settle_after_s : float, optional
        Duration of the post-plan hold, s (>= 0).

    Returns
    -------
    channels : dict
        ``t_s, pos_m, quat_xyzw, force_N, torque_Nm, stage, grip`` (see
        :func:`demo_schema`).
    info : dict
        ``steps`` (physics steps, plan and hold), ``plan_steps``, ``hold_steps``, ``wall_s``,
        ``steps_per_s``.
    """
    robot = world.robot
    if plan.n_arms != robot.n_arms:
        raise ValueError(f"plan has {plan.n_arms} arms, the world's robot has {robot.n_arms}")
    n_steps = int(round(plan.duration_s / world.dt)) + 1
    n_hold = settle_steps(world, settle_after_s)
    t_sim = np.arange(n_steps) * world.dt
    P = plan.sample(t_sim)
    zero = np.zeros_like(P.vel_m_s[0])
    recorder = Recorder(world)
    t0 = time.perf_counter()
    for i in range(n_steps + n_hold):
        j = min(i, n_steps - 1)  # past the plan: hold its last sample
        recorder.update_grips(P.grip[j], i * world.dt)
        if P.quat_xyzw is not None and hasattr(robot, "quat_des"):
            robot.quat_des = P.quat_xyzw[j]
        robot.step(P.pos_m[j], P.vel_m_s[j] if i < n_steps else zero, P.force_N[j], P.Kp[j], P.Kv[j])
        world.handle_slips()
        world.post_step(i)
        if i % world.check_every == 0:
            world.check()
        if i % record_every == 0:
            recorder.sample(i * world.dt, P.stage[j])
    world.check()
    wall = time.perf_counter() - t0
    ch = recorder.channels()
    total = n_steps + n_hold
    return ch, {
        "steps": total,
        "plan_steps": n_steps,
        "hold_steps": n_hold,
        "wall_s": wall,
        "steps_per_s": total / max(wall, 1e-9),
    }
