"""Robots: floating grippers (task-space) and Franka Panda arms (joint torque control).

Both share one controller interface::

    robot.step(q_des, qd_des, u_ff, Kp, Kv)

which applies the impedance law of paper 001, eq. (13) style,

    command = Kp (q_des - q) + Kv (qd_des - qd) + u_ff + gravity compensation,

for one physics step and advances the simulation by ``dt``. For a
:class:`FloatingGrippers` robot ``q`` is the end-effector position (m), the
command a Cartesian force (N) applied at the body's centre of mass; for a
:class:`PandaArms` robot ``q`` is the 7 joint angles (rad) and the command joint
torques (N m).

Floating gripper (fast mode)
----------------------------
A free rigid body standing for the hand of a Franka Panda, driven by
``applyExternalForce`` in ``WORLD_FRAME`` at its CoM, re-applied before every
step (external forces are cleared after each ``stepSimulation``). Its
orientation is held to ``quat_des`` by a critically-damped PD torque with
natural frequency ``rot_omega_rad_s`` (30 rad/s), scaled by the body's inertia.

The robot it stands for (constants below, each with its source):

* **Mass** :data:`PANDA_CARTESIAN_MASS_KG` = 6.5 kg: the translational
  Cartesian inertia ``Λ = (J M⁻¹ Jᵀ)⁻¹`` of PyBullet's Panda
  (``pybullet_data/franka_panda/panda.urdf``, inertias from the file) at the
  studies' start poses has eigenvalues 4.2-10.7 kg (rope) and 4.7-11.6 kg
  (towel); the mean of its diagonal is 6.4 kg (rope) and 7.2 kg (towel).
  Measured by :func:`panda_cartesian_inertia` (``tests/test_robot_limits.py``
  re-measures it). The 0.1 kg of earlier versions was the reference study's
  gripper, not a robot.
* **Force limit** :data:`PANDA_MAX_FORCE_N` = 50 N: the largest end-effector
  force the arm can exert in *every* direction at those poses with the
  URDF's (Franka datasheet) joint torque limits 87 N m (joints 1-4) and
  12 N m (joints 5-7): ``min_d max{s : |Jᵀ d s| <= τ_max}`` = 52.3 N (median
  over directions 86-106 N). The commanded force ``Kp e + Kv ė + u`` is
  clipped to this magnitude; the time spent clipped is recorded (a stall is
  an outcome, :attr:`FloatingGrippers.saturated_steps`).
* **Grip limit** :data:`GRIP_SLIP_FORCE_N` = 42 N: the Franka Hand's
  continuous grasping force, 70 N (datasheet; 140 N peak), times a friction
  coefficient of 0.3 (its plastic fingertips on a nylon rope or cotton
  cloth), on two finger pads: ``2 μ F_grip``. A grasp transmits at most this
  force; beyond it the object slips out of the fingers (see *Grasping*).

Drive: the impedance force is integrated as stable PD (Tan, Liu and Turk,
"Stable proportional-derivative controllers", IEEE CG&A 2011): the PD term is
evaluated at the predicted next state, which for a point mass gives
``F = (I + Kv dt / m)⁻¹ [Kp (x_des - x - dt v) + Kv (v_des - v)] + u``, stable
at any gain and time step (explicit PD on a light body is not: its spectral
radius exceeds 1 once ``Kv dt / m > 2``, see ``tests/test_rope_physics.py``). With the arm's mass ``Kv dt / m`` is
below 0.05 for every gain
of the studies, so the correction is a few percent.

End-effector force/torque sensing follows the paper (Sec. VII: the PR2 computed
them from the motor torques): ``force_N`` is the applied (clipped) Cartesian
force without the gravity-compensation term, ``torque_Nm`` the commanded torque.

Grasping
--------
A grasp of a rigid body is a point-to-point constraint between the gripper's
CoM and a point of the object whose ``maxForce`` is the grip limit: the
solver transmits at most that force, like static friction in the fingers. When
the object is pulled harder it lags behind the gripper; once the grasped point
is more than :data:`SLIP_DISTANCE_M` (1 cm, half the finger pad) from the
fingers, it has slipped out: the grasp is released and the slip is recorded
(:attr:`FloatingGrippers.slips`: arm, time step, force). A soft-body grasp (the
towel's anchors, which PyBullet cannot force-limit) is checked on the force the
gripper feels, ``m a - F_applied`` (low-pass filtered over 10 ms): beyond the
grip limit the cloth slips out in the same way (:meth:`FloatingGrippers.slipped_arms`).
A gripper holds what lies between its open fingers when they close (:func:`between_the_jaws`):
the Franka Hand opens 80 mm, so along the closing axis (the hand's y) the fingers sweep an object
up to :data:`HAND_STROKE_M` / 2 = 4 cm from the fingertip centre into their grip, while along the
pads' width (the hand's x) and length (the approach, the hand's z) the object must lie within the
20 mm pad, :data:`FINGER_PAD_M` / 2 from the centre. A grasp holds the point where it lies in the
fingers (the constraint's pivot on the hand starts at its offset, so closing never yanks the
object) and the pivot moves to the fingertip centre at the fingers' 50 mm/s (datasheet), at most
:data:`SEATING_S` = 0.8 s for the half-stroke: the fingers centre what they took off-centre. A slip
is a lag of more than :data:`SLIP_DISTANCE_M` behind where the fingers hold the point. A gripper that closes with
nothing between its fingers, or nothing within reach, holds nothing: a missed grasp (recorded by
the world, :meth:`lfd.sim.world.World.grasp`), never a slip.

Contacts (Panda arms)
---------------------
The Pandas' links, hand and fingers collide with the static scene (the rope's table, the
towel's floor, the whiteboard) and with the objects (rope capsules, the pipe, the cloth),
with the URDF's collision meshes and contact parameters (``pybullet_data``'s ``panda.urdf``:
finger pads with lateral friction 1.0, contact stiffness 30 kN/m and damping 1 kN s/m).
So the fingers stop on the table: their pads reach 8 mm below the fingertip centre
(``panda_grasptarget``), which therefore stays about 7 mm above the table top when the
hand is pressed onto it (measured: pressed with 60 N, the pads sink 1 mm into the contact,
``tests/test_robot_contacts.py``). What does not collide:

* an arm's own links (PyBullet's default without ``URDF_USE_SELF_COLLISION``; the URDF's
  adjacent meshes overlap at the joints);
* a fixed base with the static table or floor (both static bodies);
* the hand and fingers of an arm with the object they hold: the pads' contact with a
  held object is the grasp, which the force-limited grasp constraint models, so while it
  holds, that contact is off (:meth:`PandaArms.set_hand_contacts`) and the constraint does
  not fight a second model of the same contact; released, the contact is on again.
  The rest of the rope (beyond the held end segment) still collides with the fingers;
* the hand and fingers with a cloth (any soft body in the world when the arms are
  built): a pinch is modelled by anchors of the cloth's nodes to the fingertip centre,
  and the simulated pads do not open, so their contact with the cloth would model the
  pinch a second time and, on release, leave the cloth hooked on a pad (measured: a
  towel corner pinched and lifted 16 cm, released, stayed at 5.7 cm on a finger instead
  of falling to the table, 0.8 cm, within 0.4 s). The arm's other links collide with it.

The two arms collide with each other; arms built inside each other (bases closer than the
links' reach) are refused with a ``ValueError`` (:meth:`PandaArms.check_arms_apart`). The
floating grippers (``mode: floating``) do not collide, except the whiteboard's, which *is*
the eraser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import pybullet as p
import pybullet_data

from lfd.control import clip_torque, impedance_law, limit_norm, stable_pd_force, task_space_torque
from lfd.control.gains import as_gain_matrix
from lfd.sim.errors import SimulationDiverged
from lfd.sim.params import (
    DEFAULT_KP_N_M,
    DEFAULT_KV_N_S_M,
    GRIP_SLIP_FORCE_N,
    PANDA_CARTESIAN_MASS_KG,
    PANDA_MAX_FORCE_N,
    ROBOT_DEFAULTS,  # worlds' other parameters)
    ROBOT_RANGES,
    critical_damping,
)
from lfd.sim.pybullet_util import quat_error_rotvec

__all__ = [
    "Gripper",
    "FloatingGrippers",
    "PandaArms",
    "PandaTaskSpace",
    "GRAVITY",
    "PANDA_CARTESIAN_MASS_KG",
    "PANDA_MAX_FORCE_N",
    "GRIP_SLIP_FORCE_N",
    "SLIP_DISTANCE_M",
    "HAND_STROKE_M",
    "FINGER_PAD_M",
    "FINGER_SPEED_M_S",
    "SEATING_S",
    "between_the_jaws",
    "DEFAULT_KP_N_M",
    "DEFAULT_KV_N_S_M",
    "critical_damping",
    "panda_cartesian_inertia",
    "panda_force_limit",
    "Slip",
    "ROBOT_DEFAULTS",
    "ROBOT_RANGES",
    "object_point",
]

GRAVITY = 9.81
#: Distance (m) the grasped point may lag behind the fingers before it has slipped out (half a finger pad).
SLIP_DISTANCE_M = 0.01
#: Franka Hand travel (m): the fingers open 80 mm, 40 mm each (Franka Emika Panda datasheet).
HAND_STROKE_M = 0.08
#: Extent (m) of a finger pad along its width and its length: 20 mm (twice :data:`SLIP_DISTANCE_M`).
FINGER_PAD_M = 2 * SLIP_DISTANCE_M
#: Franka Hand finger speed (m/s): 50 mm/s per finger (datasheet).
FINGER_SPEED_M_S = 0.05
#: Time (s) the fingers take to close their half-stroke, 40 mm at 50 mm/s: how long a grasp taken off
#: the fingertip centre has to reach the fingers before a lag counts as a slip.
SEATING_S = HAND_STROKE_M / 2 / FINGER_SPEED_M_S


def between_the_jaws(offset_m, quat) -> bool:
    """Whether a point ``offset_m`` (3,) m from the fingertip centre (world frame) lies between the
    open fingers of a hand with orientation ``quat`` (xyzw): within :data:`HAND_STROKE_M` / 2 along
    the closing axis (the hand's y), within :data:`FINGER_PAD_M` / 2 along the pads' width (x) and
    along the approach (z)."""
    R = np.asarray(p.getMatrixFromQuaternion(list(map(float, quat)))).reshape(3, 3)
    o = np.asarray(offset_m, float) @ R  # components along the hand's x, y, z
    return bool(abs(o[1]) <= HAND_STROKE_M / 2 and abs(o[0]) <= FINGER_PAD_M / 2 and abs(o[2]) <= FINGER_PAD_M / 2)


@dataclass
class Slip:
    """An object slipped out of gripper ``arm`` at physics step ``step`` under ``force_N``."""

    arm: int
    step: int
    force_N: float


def panda_cartesian_inertia(cid: int, arm_id: int, q: np.ndarray, jac: np.ndarray) -> np.ndarray:
    """Translational Cartesian inertia ``(J M⁻¹ Jᵀ)⁻¹`` (3, 3) kg of a Panda at joint angles ``q`` (7,).

    ``jac`` is the (6, 7) or (3, 7) geometric Jacobian of the end effector at ``q``; the mass matrix
    comes from ``calculateMassMatrix`` (fingers at 2 cm).
    """
    qa = list(map(float, q)) + [0.02, 0.02]
    M = np.asarray(p.calculateMassMatrix(arm_id, qa, physicsClientId=cid))[:7, :7]
    J = np.asarray(jac)[:3]
    return np.linalg.inv(J @ np.linalg.solve(M, J.T))


def panda_force_limit(
    jac: np.ndarray, tau_max=(87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0), n_dirs: int = 4000, seed: int = 0
) -> tuple[float, float]:
    """``(worst, median)`` over directions of the largest end-effector force (N) with ``|Jᵀ f| <= τ_max``."""
    J = np.asarray(jac)[:3]
    d = np.random.default_rng(seed).normal(size=(n_dirs, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    s = np.min(np.asarray(tau_max)[None, :] / np.maximum(np.abs(d @ J), 1e-12), axis=1)
    return float(s.min()), float(np.median(s))


@dataclass
class _Grasp:
    cid: int
    body: int
    link: int
    local_pos: tuple = (0.0, 0.0, 0.0)
    kind: str = "p2p"  # "p2p": force-limited constraint; "anchor": soft-body anchors (force checked)
    pivot: tuple = (0.0, 0.0, 0.0)  # where the fingers hold the point, in the hand's frame (m)
    seated: bool = True  # the fingers have centred it (pivot at the fingertip centre)
    limit_N: float | None = None  # the constraint's force limit (N); None: the robot's grip limit


def _hand_point(quat, pivot) -> np.ndarray:
    """A point ``pivot`` (3,) of the hand's frame, relative to the fingertip centre, in the world frame (m)."""
    return np.asarray(p.getMatrixFromQuaternion(list(map(float, quat)))).reshape(3, 3) @ np.asarray(pivot, float)


def object_point(cid: int, body: int, link: int = -1, local_pos=(0.0, 0.0, 0.0)) -> np.ndarray:
    """World position (3,) m of the point ``local_pos`` (link frame of ``body``'s ``link``; -1: the base)."""
    if link < 0:
        x, q = p.getBasePositionAndOrientation(body, physicsClientId=cid)
    else:
        ls = p.getLinkState(body, link, physicsClientId=cid)
        x, q = ls[4], ls[5]
    R = np.asarray(p.getMatrixFromQuaternion(q)).reshape(3, 3)
    return np.asarray(x) + R @ np.asarray(local_pos, float)


def _soft_bodies(cid: int) -> list[int]:
    """Ids of the soft (deformable) bodies in the world (``getDynamicsInfo`` body type 3)."""
    ids = [p.getBodyUniqueId(i, physicsClientId=cid) for i in range(p.getNumBodies(physicsClientId=cid))]
    return [b for b in ids if p.getDynamicsInfo(b, -1, physicsClientId=cid)[10] == 3]


def _grasp_gap(cid: int, g: _Grasp, finger_pos: np.ndarray, finger_quat=(0.0, 0.0, 0.0, 1.0)) -> float:
    """Distance (m) between a constraint grasp's point on the object and where the fingers at
    ``finger_pos`` (orientation ``finger_quat``) hold it."""
    held = np.asarray(finger_pos, float) + _hand_point(finger_quat, g.pivot)
    return float(np.linalg.norm(object_point(cid, g.body, g.link, g.local_pos) - held))


@runtime_checkable
class Gripper(Protocol):
    """What a world (:class:`lfd.sim.world.World`: the rope, pipe, towel and whiteboard worlds) needs from
    its robot: ``n_arms`` grippers it moves (:meth:`step`), closes on an object (:meth:`grasp`, or
    :meth:`hold_anchors` when the world anchors a cloth to the fingers itself), opens (:meth:`release`)
    and whose grasps it checks for slips (:meth:`slipped_arms`, recorded in :attr:`slips`).

    :class:`FloatingGrippers`, :class:`PandaArms` and :class:`PandaTaskSpace` are grippers; the first two
    keep their grasps with :class:`_GraspBook`, the task-space view forwards to its :class:`PandaArms`.
    """

    @property
    def n_arms(self) -> int:
        """Number of grippers."""

    @property
    def ids(self) -> list[int]:
        """PyBullet body ids of the grippers (a world anchors a cloth to them)."""

    @property
    def grip_limit(self) -> float:
        """Largest force (N) a grasp transmits before the object slips out of the fingers."""

    @property
    def grasps(self) -> list[_Grasp | None]:
        """What each arm holds, ``None`` while its fingers are open (a world reads whether an arm holds)."""

    @property
    def slips(self) -> list[Slip]:
        """Slip events in order; a world that checks its own grasps (the towel's pinches) appends to it."""

    @property
    def steps(self) -> int:
        """Physics steps taken (slip times count in them)."""

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Fingertip positions (n_arms, 3), m, and orientations (n_arms, 4), xyzw."""

    def ee_wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """End-effector force (n_arms, 3), N, and torque (n_arms, 3), N m, on the environment."""

    def grasp(self, arm: int, body: int, link: int = -1, local_pos=(0.0, 0.0, 0.0), max_force_N: float | None = None):
        """Hold ``body``'s point ``local_pos`` (link frame of ``link``) in gripper ``arm``'s fingers, by a
        constraint that transmits at most ``max_force_N`` (default: :attr:`grip_limit`)."""

    def hold_anchors(self, arm: int) -> None:
        """Mark gripper ``arm`` as holding a soft body by anchors the world made."""

    def release(self, arm: int) -> None:
        """Open gripper ``arm`` (nothing happens if it holds nothing)."""

    def slipped_arms(self) -> list[int]:
        """Arms whose object has just slipped out of the fingers, each recorded in :attr:`slips`; the world
        releases them."""

    def step(self, q_des, qd_des, u_ff, Kp, Kv, step_sim: bool = True) -> None:
        """Apply the impedance law for one physics step (and advance the simulation if ``step_sim``)."""

    def check(self) -> None:
        """Raise :class:`~lfd.sim.errors.SimulationDiverged` if the robot's state is unphysical."""


class _GraspBook:
    """The grasp bookkeeping :class:`FloatingGrippers` and :class:`PandaArms` share (see the module
    docstring, *Grasping*): what each arm holds (:attr:`grasps`), the force-limited grasp constraint
    (made by :meth:`grasp`, seated by :meth:`_seat_grasps`, removed by :meth:`release`), the slip check
    against the grip limit (:meth:`slipped_arms`) and the record of slips (:attr:`slips`).

    A robot calls :meth:`_init_grasps` when it is built, :meth:`_seat_grasps` every step, and overrides
    the hooks where its hand differs: :meth:`_grasped` and :meth:`_released` (the Pandas switch the
    pads' contact with the held object off and on), :meth:`_anchors_held` and :meth:`_anchor_force`
    (the floating gripper checks an anchor grasp on the force it feels), :meth:`_constraint_force`
    (the force recorded at a slip). :attr:`_GRASP_LINK` is the link of the robot's bodies a grasp
    constraint attaches to.
    """

    cid: int
    dt: float
    grip_limit: float
    steps: int
    ids: list[int]
    #: link of the robot's bodies a grasp constraint attaches to (-1: the base)
    _GRASP_LINK = -1

    def _init_grasps(self, n_arms: int) -> None:
        self.grasps: list[_Grasp | None] = [None] * n_arms
        #: slip events, in order (see the module docstring)
        self.slips: list[Slip] = []

    # -- hooks ------------------------------------------------------------------------------
    def _grasped(self, arm: int, g: _Grasp) -> None:
        """Called after arm ``arm`` took the constraint grasp ``g``."""

    def _released(self, arm: int, g: _Grasp) -> None:
        """Called after the constraint of arm ``arm``'s grasp ``g`` was removed."""

    def _anchors_held(self, arm: int) -> None:
        """Called after arm ``arm`` was marked as holding by anchors."""

    def _anchor_force(self, arm: int) -> float | None:
        """Force (N) an anchor grasp of arm ``arm`` is checked on; ``None``: not force-checked."""
        return None

    def _constraint_force(self, g: _Grasp) -> float:
        """Force (N) recorded when the constraint grasp ``g`` slipped: the one the constraint transmits."""
        return float(np.linalg.norm(p.getConstraintState(g.cid, physicsClientId=self.cid)[:3]))

    # -- grasping ---------------------------------------------------------------------------
    def _attach(self, arm: int, body: int, link: int, local_pos, max_force_N) -> _Grasp:
        """A force-limited point grasp of ``body``'s point ``local_pos``, held where it lies in the fingers
        (no jump): the constraint's pivot on the hand starts at the point's offset from the fingertip
        centre and moves to the centre as the fingers close (:meth:`_seat_grasps`)."""
        pos, quat = self.ee_pose()
        R = np.asarray(p.getMatrixFromQuaternion(list(map(float, quat[arm])))).reshape(3, 3)
        off = R.T @ (object_point(self.cid, body, link, local_pos) - pos[arm])
        c = p.createConstraint(
            body,
            link,
            self.ids[arm],
            self._GRASP_LINK,
            p.JOINT_POINT2POINT,
            [0, 0, 0],
            list(local_pos),
            off.tolist(),
            physicsClientId=self.cid,
        )
        limit = self.grip_limit if max_force_N is None else float(max_force_N)
        p.changeConstraint(c, maxForce=limit, physicsClientId=self.cid)
        return _Grasp(
            c, body, link, tuple(local_pos), pivot=tuple(off), seated=bool(np.linalg.norm(off) == 0.0), limit_N=limit
        )

    def _seat_grasps(self) -> None:
        """Move each unseated grasp's pivot towards the fingertip centre at :data:`FINGER_SPEED_M_S`:
        the closing fingers centre what they took off their centre."""
        step = FINGER_SPEED_M_S * self.dt
        for g in self.grasps:
            if g is None or g.kind != "p2p" or g.seated:
                continue
            off = np.asarray(g.pivot, float)
            n = float(np.linalg.norm(off))
            off = np.zeros(3) if n <= step else off * (1.0 - step / n)
            limit = self.grip_limit if g.limit_N is None else g.limit_N
            p.changeConstraint(g.cid, jointChildPivot=off.tolist(), maxForce=limit, physicsClientId=self.cid)
            g.pivot = tuple(off)
            g.seated = not off.any()

    def grasp(self, arm: int, body: int, link: int = -1, local_pos=(0.0, 0.0, 0.0), max_force_N: float | None = None):
        """Attach ``body`` (point ``local_pos`` in its link frame) to gripper ``arm`` by a grasp that
        transmits at most ``max_force_N`` (default: the grip limit :attr:`grip_limit`) before the object
        slips; what the arm held before is released."""
        self.release(arm)
        g = self.grasps[arm] = self._attach(arm, body, link, local_pos, max_force_N)
        self._grasped(arm, g)

    def hold_anchors(self, arm: int) -> None:
        """Mark gripper ``arm`` as holding a soft body by anchors (the world made them)."""
        self.grasps[arm] = _Grasp(-1, -1, -1, kind="anchor")
        self._anchors_held(arm)

    def release(self, arm: int) -> None:
        """Open gripper ``arm``: remove its grasp constraint (an anchor grasp's anchors are the world's)."""
        g = self.grasps[arm]
        if g is not None:
            if g.kind == "p2p":
                p.removeConstraint(g.cid, physicsClientId=self.cid)
                self._released(arm, g)
            self.grasps[arm] = None

    def slipped_arms(self) -> list[int]:
        """Arms whose object has just slipped out of the fingers (recorded in :attr:`slips`).

        A constraint grasp has slipped when its grasped point lags more than :data:`SLIP_DISTANCE_M`
        behind where the fingers hold it; an anchor grasp when the force it is checked on
        (:meth:`_anchor_force`) exceeds the grip limit. The caller (the world) releases the grasp.
        """
        out = []
        pos = None
        for k, g in enumerate(self.grasps):
            if g is None:
                continue
            if g.kind == "anchor":
                f = self._anchor_force(k)
                if f is not None and f > self.grip_limit:
                    self.slips.append(Slip(k, self.steps, f))
                    out.append(k)
                continue
            if pos is None:
                pos, quat = self.ee_pose()
            if _grasp_gap(self.cid, g, pos[k], quat[k]) > SLIP_DISTANCE_M:
                self.slips.append(Slip(k, self.steps, self._constraint_force(g)))
                out.append(k)
        return out


class FloatingGrippers(_GraspBook):
    """``n_arms`` free-floating end effectors under task-space impedance control.

    Parameters
    ----------
    cid : int
        Physics client.
    start_pos : ndarray, shape (n_arms, 3)
        Initial positions in m.
    dt_s : float
        Physics time step in s.
    mass_kg : float
        Mass of each gripper (kg): the arm's Cartesian inertia
        (:data:`PANDA_CARTESIAN_MASS_KG`).
    max_force_N : float
        Magnitude the commanded Cartesian force is clipped to (N), the arm's
        force limit (:data:`PANDA_MAX_FORCE_N`); ``inf`` disables it.
    grip_force_limit_N : float
        Largest force a grasp transmits before the object slips out (N),
        :data:`GRIP_SLIP_FORCE_N`.
    half_extents_m : 3-sequence
        Box half extents of the gripper body (m); sets its inertia.
    collide : bool
        Whether the gripper collides with the scene (False for rope/towel
        grippers that hold the object by constraints, True for the eraser).
    start_quat : ndarray, shape (n_arms, 4), optional
        Initial orientations (xyzw); also the default ``quat_des``.
    friction : float
        Lateral friction of the gripper body (used when ``collide``).
    rot_omega_rad_s : float
        Natural frequency of the orientation-hold PD.
    max_speed_m_s : float
        Speed above which the simulation is declared diverged.
    rgba : 4-sequence
        Visual colour.
    maximal : bool
        Create the body in maximal coordinates (needed to anchor soft bodies in
        the deformable world); default False (multibody, so grasp-constraint
        forces can be read with ``getConstraintState``).
    """

    dof = 3

    def __init__(
        self,
        cid,
        start_pos,
        dt_s,
        mass_kg=PANDA_CARTESIAN_MASS_KG,
        half_extents_m=(0.02, 0.02, 0.02),
        collide=False,
        start_quat=None,
        friction=0.5,
        rot_omega_rad_s=30.0,
        max_speed_m_s=10.0,
        rgba=(0.2, 0.2, 0.8, 1),
        maximal: bool = False,
        max_force_N: float = PANDA_MAX_FORCE_N,
        grip_force_limit_N: float = GRIP_SLIP_FORCE_N,
    ):
        self.cid = cid
        self.dt = float(dt_s)
        self.mass = float(mass_kg)
        if self.mass <= 0:
            raise ValueError(f"gripper mass_kg must be > 0, got {mass_kg}")
        self.max_force = float(max_force_N)
        self.grip_limit = float(grip_force_limit_N)
        if not self.max_force > 0 or not self.grip_limit > 0:
            raise ValueError(f"max_force_N and grip_force_limit_N must be > 0, got {max_force_N}, {grip_force_limit_N}")
        start_pos = np.atleast_2d(np.asarray(start_pos, float))
        self.n_arms = start_pos.shape[0]
        if start_quat is None:
            start_quat = np.tile([0, 0, 0, 1.0], (self.n_arms, 1))
        self.quat_des = np.array(start_quat, float).reshape(self.n_arms, 4)
        he = np.asarray(half_extents_m, float)
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=he.tolist(), physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=he.tolist(), rgbaColor=list(rgba), physicsClientId=cid)
        self.ids = []
        for k in range(self.n_arms):
            b = p.createMultiBody(
                self.mass,
                col,
                vis,
                start_pos[k].tolist(),
                self.quat_des[k].tolist(),
                useMaximalCoordinates=bool(maximal),
                physicsClientId=cid,
            )
            p.changeDynamics(
                b, -1, linearDamping=0.0, angularDamping=0.0, lateralFriction=friction, physicsClientId=cid
            )
            if not collide:
                p.setCollisionFilterGroupMask(b, -1, 0, 0, physicsClientId=cid)
            self.ids.append(b)
        self._multibody = not bool(maximal)
        # body-frame principal inertia for the orientation PD
        self.inertia = np.asarray(p.getDynamicsInfo(self.ids[0], -1, physicsClientId=cid)[2], float)
        self.rot_omega = float(rot_omega_rad_s)
        self.max_speed = float(max_speed_m_s)
        self._init_grasps(self.n_arms)
        self.last_force = np.zeros((self.n_arms, 3))
        self.last_torque = np.zeros((self.n_arms, 3))
        self._Kp_max = 0.0
        self._Kv_max = 0.0
        #: physics steps (per arm) on which the commanded force was clipped to ``max_force_N``
        self.saturated_steps = np.zeros(self.n_arms, int)
        self.steps = 0
        self._felt = np.zeros((self.n_arms, 3))  # low-pass filtered external force on each gripper (N)
        self._prev_vel: np.ndarray | None = None

    # -- state -----------------------------------------------------------------------------
    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(pos (n,3) m, quat (n,4) xyzw, vel (n,3) m/s, omega (n,3) rad/s)``."""
        pos = np.empty((self.n_arms, 3))
        quat = np.empty((self.n_arms, 4))
        vel = np.empty((self.n_arms, 3))
        om = np.empty((self.n_arms, 3))
        for k, b in enumerate(self.ids):
            x, q = p.getBasePositionAndOrientation(b, physicsClientId=self.cid)
            v, w = p.getBaseVelocity(b, physicsClientId=self.cid)
            pos[k], quat[k], vel[k], om[k] = x, q, v, w
        return pos, quat, vel, om

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        pos, quat, _, _ = self.state()
        return pos, quat

    def ee_wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """Last commanded end-effector force (N) and torque (N m), without gravity compensation."""
        return self.last_force.copy(), self.last_torque.copy()

    # -- grasping (the hooks of _GraspBook) -------------------------------------------------
    def _anchors_held(self, arm: int) -> None:
        self._felt[arm] = 0.0

    def _anchor_force(self, arm: int) -> float:
        """The filtered force the gripper feels (:meth:`step`): an anchor grasp is force-checked on it."""
        return float(np.linalg.norm(self._felt[arm]))

    def _constraint_force(self, g: _Grasp) -> float:
        """The grasp constraint's force; the grip limit for a maximal-coordinate body (whose constraint
        force PyBullet does not report)."""
        f = (
            float(np.linalg.norm(p.getConstraintState(g.cid, physicsClientId=self.cid)[:3]))
            if self._multibody
            else self.grip_limit
        )
        return max(f, 0.0)

    # -- control ---------------------------------------------------------------------------
    def step(self, q_des, qd_des, u_ff, Kp, Kv, step_sim: bool = True) -> None:
        """Apply the impedance law for one step and advance the simulation.

        Parameters
        ----------
        q_des, qd_des, u_ff : ndarray, shape (n_arms, 3)
            Desired positions (m), velocities (m/s) and feed-forward forces (N).
        Kp, Kv : ndarray, shape (n_arms, 3, 3) (or broadcastable: scalar, (3,), (3,3))
            Stiffness (N/m) and damping (N s/m) matrices.
        step_sim : bool
            Call ``stepSimulation`` after applying the command.
        """
        n = self.n_arms
        q_des = np.asarray(q_des, float).reshape(n, 3)
        qd_des = np.asarray(qd_des, float).reshape(n, 3)
        u_ff = np.asarray(u_ff, float).reshape(n, 3)
        Kp = as_gain_matrix(Kp, n, 3)
        Kv = as_gain_matrix(Kv, n, 3)
        pos, quat, vel, om = self.state()
        dt, m = self.dt, self.mass
        if self._prev_vel is not None:  # the force the gripper felt over the last step: m a - F_applied
            felt = m * (vel - self._prev_vel) / dt - self.last_force
            a = min(1.0, dt / 0.01)  # 10 ms low-pass
            self._felt += a * (felt - self._felt)
        # stable PD (Tan et al. 2011): the PD term at the predicted next state
        F = stable_pd_force(Kp, Kv, q_des, pos, qd_des, vel, u_ff, dt, m)
        F, over = limit_norm(F, self.max_force)
        if np.any(over):  # the arm's force limit: a stall, not a failure
            self.saturated_steps += over
        self.steps += 1
        self.last_force = F
        self._prev_vel = vel
        self._Kp_max = max(self._Kp_max, float(np.abs(Kp).max()))
        self._Kv_max = max(self._Kv_max, float(np.abs(Kv).max()))
        w2 = self.rot_omega**2
        for k, b in enumerate(self.ids):
            Fg = F[k] + np.array([0.0, 0.0, self.mass * GRAVITY])  # gravity compensation
            p.applyExternalForce(b, -1, Fg.tolist(), pos[k].tolist(), p.WORLD_FRAME, physicsClientId=self.cid)
            # orientation hold: tau = R I R^T (w^2 e - 2 w omega)
            e = quat_error_rotvec(self.quat_des[k], quat[k])
            R = np.asarray(p.getMatrixFromQuaternion(quat[k].tolist())).reshape(3, 3)
            Iw = R @ np.diag(self.inertia) @ R.T
            tau = Iw @ (w2 * e - 2.0 * self.rot_omega * om[k])
            self.last_torque[k] = tau
            p.applyExternalTorque(b, -1, tau.tolist(), p.WORLD_FRAME, physicsClientId=self.cid)
        self._seat_grasps()
        if step_sim:
            p.stepSimulation(physicsClientId=self.cid)

    def check(self) -> None:
        """Raise :class:`SimulationDiverged` on NaN or runaway speed of a gripper."""
        pos, _, vel, _ = self.state()
        speed = np.linalg.norm(vel, axis=1)
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))) or np.any(speed > self.max_speed):
            bad = float(np.nanmax(np.where(np.isfinite(speed), speed, np.inf)))
            raise SimulationDiverged(
                f"floating gripper diverged (speed {bad:.3g} m/s > {self.max_speed} m/s or NaN) with dt={self.dt} s, "
                f"gripper mass={self.mass} kg, max Kp={self._Kp_max:.4g} N/m, max Kv={self._Kv_max:.4g} N s/m "
                f"(Kv*dt/m={self._Kv_max * self.dt / self.mass:.3g}, "
                f"Kp*dt^2/m={self._Kp_max * self.dt**2 / self.mass:.3g}; "
                "both must stay well below 1): lower the gains, lower dt_s or raise gripper_mass_kg"
            )


class PandaArms(_GraspBook):
    """``n_arms`` Franka Panda arms under joint torque control with gravity compensation.

    Loaded from ``pybullet_data/franka_panda/panda.urdf`` with
    ``URDF_USE_INERTIA_FROM_FILE`` (without it PyBullet recomputes inertias from
    the collision meshes and gravity compensation fails; measured here).
    The default velocity motors are disabled, then every step applies::

        tau = Kp (q_des - q) + Kv (qd_des - qd) + u_ff + g(q)        (TORQUE_CONTROL)

    with ``g(q)`` from ``calculateInverseDynamics`` at zero velocity and
    acceleration. Task-space feed-forward forces are mapped by the Jacobian
    transpose, ``u_ff = J^T f`` (paper 001, Sec. VI-D), see :meth:`jacobian`.
    End-effector wrenches are estimated from the applied torques without the
    gravity and inertial terms as ``w = J^{+T} tau_ext`` (the paper's PR2
    method, see :meth:`ee_wrench`).

    Parameters
    ----------
    cid : int
        Physics client.
    bases : ndarray, shape (n_arms, 3)
        Base positions (m).
    base_yaws : sequence of float
        Base yaw angles (rad).
    q0 : ndarray, shape (7,)
        Initial joint angles (rad).
    dt_s : float
        Time step (s).
    max_speed_rad_s : float
        Joint speed above which the simulation is declared diverged.
    """

    dof = 7
    EE_LINK = 11  # panda_grasptarget (fingertip centre)
    _GRASP_LINK = EE_LINK  # a grasp constraint holds the object at the fingertip centre
    #: links of the Franka Hand with collision shapes: panda_hand, panda_leftfinger, panda_rightfinger
    HAND_LINKS = (8, 9, 10)
    ARM_JOINTS = list(range(7))
    Q0 = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.785])

    def __init__(self, cid, bases, base_yaws=None, q0=None, dt_s=1e-3, max_speed_rad_s=20.0):
        self.cid = cid
        self.dt = float(dt_s)
        bases = np.atleast_2d(np.asarray(bases, float))
        self.n_arms = bases.shape[0]
        base_yaws = np.zeros(self.n_arms) if base_yaws is None else np.asarray(base_yaws, float)
        q0 = self.Q0 if q0 is None else np.asarray(q0, float)
        path = pybullet_data.getDataPath() + "/franka_panda/panda.urdf"
        self.ids = []
        for k in range(self.n_arms):
            b = p.loadURDF(
                path,
                bases[k].tolist(),
                p.getQuaternionFromEuler([0, 0, float(base_yaws[k])]),
                useFixedBase=True,
                flags=p.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=cid,
            )
            n_j = p.getNumJoints(b, physicsClientId=cid)
            for j in range(n_j):
                p.changeDynamics(b, j, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
            for j, qj in zip(self.ARM_JOINTS, q0):
                p.resetJointState(b, j, float(qj), 0.0, physicsClientId=cid)
            for j in (9, 10):  # fingers: half open, held by position motors
                p.resetJointState(b, j, 0.02, physicsClientId=cid)
                p.setJointMotorControl2(b, j, p.POSITION_CONTROL, targetPosition=0.02, force=20, physicsClientId=cid)
            p.setJointMotorControlArray(b, self.ARM_JOINTS, p.VELOCITY_CONTROL, forces=[0.0] * 7, physicsClientId=cid)
            self.ids.append(b)
        self.n_joints = p.getNumJoints(self.ids[0], physicsClientId=cid)
        for body in _soft_bodies(cid):  # a cloth is held by anchors, not by the pads (module docstring, *Contacts*)
            for k in range(self.n_arms):
                self.set_hand_contacts(k, body, -1, False)
        self._base_R = [
            np.asarray(p.getMatrixFromQuaternion(p.getBasePositionAndOrientation(b, physicsClientId=cid)[1])).reshape(
                3, 3
            )
            for b in self.ids
        ]
        self.max_speed = float(max_speed_rad_s)
        self._init_grasps(self.n_arms)
        self.last_tau = np.zeros((self.n_arms, 7))
        self._Kp_max = 0.0
        self._Kv_max = 0.0
        self.grip_limit = GRIP_SLIP_FORCE_N
        #: joint torque limits (N m) from the URDF (Franka datasheet: 87 N m joints 1-4, 12 N m joints 5-7)
        self.tau_max = np.array([p.getJointInfo(self.ids[0], j, physicsClientId=cid)[10] for j in self.ARM_JOINTS])
        self.saturated_steps = np.zeros(self.n_arms, int)
        self.steps = 0
        self._qd_before: np.ndarray | None = None  # joint velocities at the start of the last step
        #: force (n_arms, 3), N, the arm's model adds to every Cartesian command (a held payload's weight)
        self.support_force_N = np.zeros((self.n_arms, 3))

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(q (n,7) rad, qd (n,7) rad/s)``."""
        q = np.empty((self.n_arms, 7))
        qd = np.empty((self.n_arms, 7))
        for k, b in enumerate(self.ids):
            st = p.getJointStates(b, self.ARM_JOINTS, physicsClientId=self.cid)
            q[k] = [s[0] for s in st]
            qd[k] = [s[1] for s in st]
        return q, qd

    def gravity(self, k: int, q: np.ndarray) -> np.ndarray:
        """Gravity torques g(q) (N m) of arm ``k`` (fingers at their current opening)."""
        b = self.ids[k]
        fingers = [p.getJointState(b, j, physicsClientId=self.cid)[0] for j in (9, 10)]
        qa = list(map(float, q)) + fingers
        tau = p.calculateInverseDynamics(b, qa, [0.0] * 9, [0.0] * 9, physicsClientId=self.cid)
        return np.asarray(tau[:7])

    def jacobian(self, k: int, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (6, 7) of the fingertip centre in the world frame: rows [linear; angular]."""
        b = self.ids[k]
        fingers = [p.getJointState(b, j, physicsClientId=self.cid)[0] for j in (9, 10)]
        qa = list(map(float, q)) + fingers
        lin, ang = p.calculateJacobian(b, self.EE_LINK, [0, 0, 0], qa, [0.0] * 9, [0.0] * 9, physicsClientId=self.cid)
        # calculateJacobian answers in the base frame (measured: a yawed base rotates its columns)
        R = self._base_R[k]
        return np.vstack([R @ np.asarray(lin)[:, :7], R @ np.asarray(ang)[:, :7]])

    def ee_pose(self) -> tuple[np.ndarray, np.ndarray]:
        pos = np.empty((self.n_arms, 3))
        quat = np.empty((self.n_arms, 4))
        for k, b in enumerate(self.ids):
            ls = p.getLinkState(b, self.EE_LINK, computeForwardKinematics=True, physicsClientId=self.cid)
            pos[k], quat[k] = ls[4], ls[5]
        return pos, quat

    def inertial_torque(self, k: int, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """``M(q) qdd + C(q, qd) qd`` (N m) of arm ``k``: the torque its own links take to move.

        From ``calculateInverseDynamics`` (Featherstone's recursive Newton-Euler
        on the URDF's inertias) minus the gravity term; fingers at rest.
        """
        b = self.ids[k]
        fingers = [p.getJointState(b, j, physicsClientId=self.cid)[0] for j in (9, 10)]
        qa = list(map(float, q)) + fingers
        tau = p.calculateInverseDynamics(
            b, qa, list(map(float, qd)) + [0.0, 0.0], list(map(float, qdd)) + [0.0, 0.0], physicsClientId=self.cid
        )
        return np.asarray(tau[:7]) - self.gravity(k, q)

    def ee_wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """Wrench the fingertips exert on the environment, estimated from the joint torques (paper 001, Sec. VII).

        The paper records forces from the PR2's joint torques; here the same
        estimate is made from the motor torques of the last step, with the arm's
        own dynamics taken out::

            τ_ext = τ_motor − g(q) − (M(q) q̈ + C(q, q̇) q̇),    w = J⁺ᵀ τ_ext

        ``q̈`` is the joint acceleration over the last step, ``(q̇_now −
        q̇_before) / dt``, and ``M q̈ + C q̇`` comes from the URDF's inertias
        (:meth:`inertial_torque`). Without this term a fast reach records the
        force that accelerates the arm's links as if it pushed on the object.
        Before the first step the estimate is the torque estimate alone.
        """
        q, qd = self.joint_state()
        F = np.empty((self.n_arms, 3))
        M = np.empty((self.n_arms, 3))
        for k in range(self.n_arms):
            J = self.jacobian(k, q[k])
            tau = self.last_tau[k]
            if self._qd_before is not None:
                qdd = (qd[k] - self._qd_before[k]) / self.dt
                tau = tau - self.inertial_torque(k, q[k], qd[k], qdd)
            w = np.linalg.lstsq(J.T, tau, rcond=None)[0]
            F[k], M[k] = w[:3], w[3:]
        return F, M

    def _limits(self) -> tuple[list[float], list[float]]:
        """Lower and upper limits (rad) of the 7 arm joints, from the URDF."""
        if not hasattr(self, "_joint_limits"):
            info = [p.getJointInfo(self.ids[0], j, physicsClientId=self.cid) for j in self.ARM_JOINTS]
            self._joint_limits = ([float(i[8]) for i in info], [float(i[9]) for i in info])
        return self._joint_limits

    def inverse_kinematics(self, k: int, pos, quat=None, iters: int = 50) -> np.ndarray:
        """Joint angles (7,) reaching ``pos`` (and ``quat``) with the fingertip centre."""
        b = self.ids[k]
        kw = dict(maxNumIterations=iters, residualThreshold=1e-5, physicsClientId=self.cid)
        target = [list(pos)] if quat is None else [list(pos), list(quat)]
        sol = np.asarray(p.calculateInverseKinematics(b, self.EE_LINK, *target, **kw)[:7])
        lo, hi = self._limits()
        if np.all(sol >= lo) and np.all(sol <= hi):
            return sol
        # the plain solver can return a wrist beyond the URDF's limits (e.g. joint 7 at 3.16 rad against its
        # 2.97 rad), which the joint-space planner then clips: solve again in the null space of the limits
        q_now, _ = self.joint_state()
        kw.update(
            lowerLimits=lo + [0.0, 0.0],
            upperLimits=hi + [0.04, 0.04],  # + the two finger joints
            jointRanges=[high - low for low, high in zip(lo, hi)] + [0.04, 0.04],
            restPoses=list(map(float, q_now[k])) + [0.02, 0.02],
        )
        return np.asarray(p.calculateInverseKinematics(b, self.EE_LINK, *target, **kw)[:7])

    def check_arms_apart(self, tol_m: float = 0.005) -> None:
        """Refuse arms whose links overlap (deeper than ``tol_m``, m): two real arms cannot stand inside
        each other, and their contacts would throw them apart at the first step.

        Raises
        ------
        ValueError
            Naming the arms, the overlapping links, the depth and the distance of their bases.
        """
        for a in range(self.n_arms):
            for b in range(a + 1, self.n_arms):
                cps = p.getClosestPoints(self.ids[a], self.ids[b], 0.0, physicsClientId=self.cid)
                worst = min(cps, key=lambda c: c[8], default=None)
                if worst is not None and worst[8] < -tol_m:
                    pa = p.getBasePositionAndOrientation(self.ids[a], physicsClientId=self.cid)[0]
                    pb = p.getBasePositionAndOrientation(self.ids[b], physicsClientId=self.cid)[0]
                    raise ValueError(
                        f"Panda arms {a} and {b} overlap: link {worst[3]} of arm {a} and link {worst[4]} of arm "
                        f"{b} are {100 * -worst[8]:.1f} cm inside each other, with bases "
                        f"{100 * float(np.linalg.norm(np.subtract(pa, pb)[:2])):.0f} cm apart; the arms collide, "
                        "so place their bases farther apart (the world's Panda base placement)"
                    )

    def set_hand_contacts(self, arm: int, body: int, link: int = -1, enabled: bool = True) -> None:
        """Enable or disable the contacts of arm ``arm``'s hand and fingers (:attr:`HAND_LINKS`) with
        ``body``'s ``link``.

        A held object's contact with the finger pads *is* the grasp, which the force-limited grasp
        constraint models (see the module docstring, *Contacts*); while it is held, the pads' contact
        with it is therefore off, so the constraint does not fight a second model of the same contact.
        """
        for j in self.HAND_LINKS:
            p.setCollisionFilterPair(self.ids[arm], body, j, link, int(bool(enabled)), physicsClientId=self.cid)

    # -- grasping (the hooks of _GraspBook; anchor grasps of the towel on the arms are not force-checked here:
    # the joint torques of a multibody arm do not give the anchor force, lfd.sim.towel checks its pinches)
    def _grasped(self, arm: int, g: _Grasp) -> None:
        """The pads' contact with the held object is off while the constraint holds it (module docstring,
        *Contacts*)."""
        self.set_hand_contacts(arm, g.body, g.link, False)

    def _released(self, arm: int, g: _Grasp) -> None:
        self.set_hand_contacts(arm, g.body, g.link, True)

    def step(self, q_des, qd_des, u_ff, Kp, Kv, step_sim: bool = True) -> None:
        """Joint-space impedance law for one step (see class docstring).

        Parameters
        ----------
        q_des, qd_des : ndarray, shape (n_arms, 7)
            Desired joint angles (rad) and velocities (rad/s).
        u_ff : ndarray, shape (n_arms, 7)
            Feed-forward joint torques (N m), e.g. ``J^T f``.
        Kp, Kv : ndarray, shape (n_arms, 7, 7) or broadcastable
            Joint stiffness (N m/rad) and damping (N m s/rad).
        """
        n = self.n_arms
        q_des = np.asarray(q_des, float).reshape(n, 7)
        qd_des = np.asarray(qd_des, float).reshape(n, 7)
        u_ff = np.asarray(u_ff, float).reshape(n, 7)
        Kp = as_gain_matrix(Kp, n, 7)
        Kv = as_gain_matrix(Kv, n, 7)
        self._Kp_max = max(self._Kp_max, float(np.abs(Kp).max()))
        self._Kv_max = max(self._Kv_max, float(np.abs(Kv).max()))
        q, qd = self.joint_state()
        self._qd_before = qd
        self.steps += 1
        for k, b in enumerate(self.ids):
            tau = impedance_law(Kp[k], Kv[k], q_des[k], q[k], qd_des[k], qd[k], u_ff[k])
            tau, clipped = clip_torque(tau, self.tau_max)
            if clipped:  # the motors' torque limits: the arm stalls
                self.saturated_steps[k] += 1
            self.last_tau = self.last_tau.copy()
            self.last_tau[k] = tau
            tau_g = tau + self.gravity(k, q[k])
            p.setJointMotorControlArray(
                b, self.ARM_JOINTS, p.TORQUE_CONTROL, forces=tau_g.tolist(), physicsClientId=self.cid
            )
        self._seat_grasps()
        if step_sim:
            p.stepSimulation(physicsClientId=self.cid)

    def check(self) -> None:
        q, qd = self.joint_state()
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))) or np.abs(qd).max() > self.max_speed:
            raise SimulationDiverged(
                f"Panda arm diverged (joint speed {np.nanmax(np.abs(qd)):.3g} rad/s > {self.max_speed} or NaN) "
                f"with dt={self.dt} s, max Kp={self._Kp_max:.4g} N m/rad, max Kv={self._Kv_max:.4g} N m s/rad: "
                "lower the joint gains or dt_s, and load the URDF with URDF_USE_INERTIA_FROM_FILE"
            )


class PandaTaskSpace:
    """Task-space view of :class:`PandaArms` with the floating gripper's interface.

    ``step(x_des, xd_des, u_ff, Kp, Kv)`` takes end-effector positions (m),
    velocities, forces (N) and Cartesian gains, like
    :class:`FloatingGrippers`, and maps them to joint torques by the Jacobian
    transpose (paper 001, Sec. VI-D)::

        f   = Kp (x_des - x) + Kv (xd_des - J_v qd) + u_ff
        m   = R I_c (w^2 e_R - 2 w omega)                    (orientation hold)
        tau = J_v^T f + J_w^T m + N K_n (q0 - q) - D_n qd     (N: null-space projector)

    which is then applied through :meth:`PandaArms.step` with zero joint
    stiffness and the posture term as feed-forward torque, so the shared
    ``step(q_des, qd_des, u_ff, Kp, Kv)`` interface does the work. The arm's
    links, hand and fingers collide with the scene and its objects (see the
    module docstring, *Contacts*).

    Parameters
    ----------
    cid : int
        Physics client.
    bases : ndarray, shape (n_arms, 3)
        Arm base positions (m).
    base_yaws : sequence of float
        Base yaws (rad).
    start_pos : ndarray, shape (n_arms, 3)
        Initial fingertip positions; reached by IK at construction.
    dt_s : float
        Time step (s).
    rot_stiffness_Nm_rad : float
        Orientation-hold stiffness (N m/rad); damping is critical for 0.05 kg m^2.
    null_stiffness_Nm_rad : float
        Posture stiffness towards the start configuration (N m/rad).
    joint_damping_Nms_rad : float
        Joint damping ``D_n`` (N m s/rad).
    """

    dof = 3

    def __init__(
        self,
        cid,
        bases,
        base_yaws,
        start_pos,
        dt_s=1e-3,
        rot_stiffness_Nm_rad=30.0,
        null_stiffness_Nm_rad=5.0,
        joint_damping_Nms_rad=2.0,
    ):
        self.arms = PandaArms(cid, bases, base_yaws, dt_s=dt_s)
        self.cid = cid
        self.dt = float(dt_s)
        self.n_arms = self.arms.n_arms
        self.ids = self.arms.ids
        self.mass = PANDA_CARTESIAN_MASS_KG  # Cartesian inertia (kg) for default damping choices
        down = p.getQuaternionFromEuler([math.pi, 0, 0])
        self.quat_des = np.tile(np.asarray(down), (self.n_arms, 1))
        start_pos = np.atleast_2d(np.asarray(start_pos, float))
        for k, b in enumerate(self.ids):
            for _ in range(3):
                q = self.arms.inverse_kinematics(k, start_pos[k], self.quat_des[k], iters=200)
                for j, qj in enumerate(q):
                    p.resetJointState(b, j, float(qj), 0.0, physicsClientId=cid)
        self.arms.check_arms_apart()  # the arms collide with each other: they must not start inside each other
        self.q0, _ = self.arms.joint_state()
        self.k_rot = float(rot_stiffness_Nm_rad)
        self.d_rot = 2.0 * math.sqrt(self.k_rot * 0.05)
        self.k_null = float(null_stiffness_Nm_rad)
        self.d_joint = float(joint_damping_Nms_rad)
        self.last_force = np.zeros((self.n_arms, 3))
        self.last_torque = np.zeros((self.n_arms, 3))
        self._Kp_max = 0.0

    @property
    def grasps(self):
        return self.arms.grasps

    @property
    def grip_limit(self) -> float:
        """Largest force a grasp transmits before the object slips (N), the arms' :attr:`PandaArms.grip_limit`."""
        return self.arms.grip_limit

    def ee_pose(self):
        return self.arms.ee_pose()

    def ee_wrench(self):
        """End-effector wrench estimated from the motor torques (the paper's PR2 method), without the
        support of a held payload (:attr:`PandaArms.support_force_N`)."""
        F, M = self.arms.ee_wrench()
        return F - self.arms.support_force_N, M

    def grasp(self, arm, body, link=-1, local_pos=(0.0, 0.0, 0.0), max_force_N=None):
        self.arms.grasp(arm, body, link, local_pos, max_force_N)

    def hold_anchors(self, arm):
        self.arms.hold_anchors(arm)

    def release(self, arm):
        self.arms.release(arm)

    def slipped_arms(self):
        return self.arms.slipped_arms()

    @property
    def slips(self):
        return self.arms.slips

    @property
    def saturated_steps(self):
        return self.arms.saturated_steps

    @property
    def steps(self):
        return self.arms.steps

    def step(self, q_des, qd_des, u_ff, Kp, Kv, step_sim: bool = True) -> None:
        """Cartesian impedance step (see class docstring); same signature as :meth:`FloatingGrippers.step`."""
        n = self.n_arms
        x_des = np.asarray(q_des, float).reshape(n, 3)
        xd_des = np.asarray(qd_des, float).reshape(n, 3)
        u = np.asarray(u_ff, float).reshape(n, 3) + self.arms.support_force_N  # a held payload's weight
        Kp = as_gain_matrix(Kp, n, 3)
        Kv = as_gain_matrix(Kv, n, 3)
        self._Kp_max = max(self._Kp_max, float(np.abs(Kp).max()))
        q, qd = self.arms.joint_state()
        pos, quat = self.arms.ee_pose()
        tau = np.empty((n, 7))
        for k in range(n):
            J = self.arms.jacobian(k, q[k])
            xd = J[:3] @ qd[k]
            w = J[3:] @ qd[k]
            f = impedance_law(Kp[k], Kv[k], x_des[k], pos[k], xd_des[k], xd, u[k])
            m = self.k_rot * quat_error_rotvec(self.quat_des[k], quat[k]) - self.d_rot * w
            self.last_force[k], self.last_torque[k] = f, m
            # posture torque projected into the null space of the task Jacobian
            tau[k] = task_space_torque(J, f, m, q[k], self.q0[k], self.k_null)
        self.arms.step(q, np.zeros((n, 7)), tau, 0.0, self.d_joint, step_sim=step_sim)

    def check(self) -> None:
        self.arms.check()
