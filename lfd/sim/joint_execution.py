"""Joint-space execution of a task-space variable-impedance plan on Panda arms (paper 001, Sec. VI-D).

The plan
--------
A :class:`~lfd.control.plan.ControllerPlan` of ``T`` samples at strictly increasing times ``t_s``
(T,) s holds, per arm ``k`` of ``n_arms``, the mean fingertip position ``x̄_t`` (``pos_m``,
(T, n_arms, 3), m), optionally an orientation (``quat_xyzw``, (T, n_arms, 4), xyzw), the
feed-forward force ``ū_t`` (``force_N``, (T, n_arms, 3), N) and the task gains ``Kp_t``
(T, n_arms, 3, 3) N/m and ``Kv_t`` (T, n_arms, 3, 3) N s/m. It is executed in three steps.

1. **Joint trajectory** (:func:`joint_trajectory`). ``θ_t`` (T, n_arms, 7) rad approximately
   minimises, per arm::

       Σ_t ||W (x̄_t − FK(θ_t))||² + (lever_m smooth_s³)² Σ_t ||d³θ/dt³||²,   lo ≤ θ_t ≤ hi

   with ``W = diag(1, 1, 1, w_R, w_R, w_R)`` (``w_R = rot_weight_m``, m/rad; the rotation rows
   only with an orientation target), ``FK`` the fingertip frame of :class:`~lfd.sim.robot.PandaArms`
   and ``lo``, ``hi`` (7,) rad the URDF joint limits (:func:`joint_limits`). It is found by
   damped-least-squares IK at every step, warm-started along the path from the arms' current angles,
   then a few Gauss-Newton passes on the whole cost. The orientation target is the plan's
   ``quat_xyzw``, else the robot's ``quat_des`` (fingers down). ``θ̇_t = np.gradient(θ, t_s)`` rad/s.
2. **Joint gains** (:func:`joint_plan`, Sec. VI-D, through :func:`lfd.control.to_joint_space`). With
   ``J = [Jv; Jω]`` the 6x7 geometric fingertip Jacobian at ``θ_t`` (linear rows m/rad, angular
   rows rad/rad)::

       Kθp_t = Jvᵀ Kp_t Jv + Jωᵀ K_R Jω + Kθp,pd        (7, 7) per arm, N m/rad
       Kθv_t = Jvᵀ Kv_t Jv + Jωᵀ D_R Jω + Kθv,pd        (7, 7) per arm, N m s/rad

   i.e. the paper's ``Jᵀ K J + Kθ,pd`` with the 6x6 task gains ``diag(Kp_t, K_R I₃)``,
   ``diag(Kv_t, D_R I₃)``. The paper's gains cover the six degrees of freedom of the end effector
   (Sec. VI-C); ours learn the three positions, and the rotational block ``K_R``, ``D_R`` is the
   robot's orientation hold, the same for every method; ``rot_kp = rot_kv = 0`` gives the
   position-only conversion ``Jvᵀ K Jv + Kθ,pd``. The low PD gains ``Kθ·,pd`` hold the one redundant
   degree of freedom.
3. **Execution** (:func:`execute_joint_plan`, :func:`joint_step`), every physics step of ``dt`` s::

       τ = Kθp_t (θ_t − θ) + Kθv_t (θ̇_t − θ̇) + Jv(θ)ᵀ (ū_t + f_s)      (+ g(θ) by PandaArms.step)

   with ``θ``, ``θ̇`` the observed joint state, the feed-forward mapped at the *observed* angles (as
   :func:`lfd.impedance.joint_torque`), ``f_s`` (n_arms, 3) N a held payload's weight
   (:attr:`~lfd.sim.robot.PandaArms.support_force_N`) and ``g(θ)`` the model's gravity torque,
   added after ``τ`` is clipped to the motors' torque limits.
   ``θ_t``, ``θ̇_t`` and the gains are interpolated linearly from ``t_s`` to the physics times;
   ``ū_t``, grip and stage come from ``plan.sample``. After the last sample the arms hold ``θ_T``
   with ``θ̇ = 0`` (gains, force and grip of the last sample) for ``settle_after_s``.

Invariants
----------
* Every ``θ_t`` lies within ``[lo + 1e-4, hi − 1e-4]`` rad.
* ``Kθp_t``, ``Kθv_t`` are symmetric whenever ``Kp_t``, ``Kv_t`` and the PD gains are, and
  positive definite when, in addition, the task gains are positive semi-definite and the PD gains
  positive definite; the interpolated gains between two samples are convex combinations of theirs.
* Planning leaves the simulation untouched: forward kinematics runs on the world's own client and
  every joint's position and velocity is restored exactly afterwards (:class:`_ScratchKinematics`).
* A target the per-step IK misses by more than ``tol_m`` (0.02 m) raises :class:`UnreachableTarget`;
  :func:`execute_joint_plan` then holds the pose with :data:`PANDA_DEFAULT_KP`,
  :data:`PANDA_DEFAULT_KV` and reports ``unreachable = 1``. The smoothed trajectory's lag behind a
  plan faster than the smoothing band is reported (``fk_error_m``), not refused, by :func:`joint_plan`.

Default gains and their sources
-------------------------------
* :data:`PANDA_DEFAULT_KP` = [600, 600, 600, 600, 250, 150, 50] N m/rad and :data:`PANDA_DEFAULT_KV`
  = [50, 50, 50, 50, 30, 25, 15] N m s/rad: the joint impedance of libfranka's
  ``joint_impedance_control`` example (Franka Emika), taken as "the robot's defaults".
* :data:`DEFAULT_KP_PD` = 0.01 :data:`PANDA_DEFAULT_KP` = [6, 6, 6, 6, 2.5, 1.5, 0.5] N m/rad and
  :data:`DEFAULT_KV_PD` = 0.01 :data:`PANDA_DEFAULT_KV` = [0.5, 0.5, 0.5, 0.5, 0.3, 0.25, 0.15]
  N m s/rad: "1 % of the robot's defaults" (paper 001, Sec. VI-D).
* :data:`DEFAULT_ROT_KP` = ``K_R`` = 30 N m/rad: the orientation hold of
  :class:`lfd.sim.robot.PandaTaskSpace` (``rot_stiffness_Nm_rad``), the controller the scripted
  teachers demonstrate with; a choice of this project (neither the paper nor a datasheet gives it).
* :data:`DEFAULT_ROT_KV` = ``D_R`` = 2 sqrt(K_R x 0.05 kg m²) = 2.45 N m s/rad: critical damping of
  the 0.05 kg m² rotational inertia that :class:`~lfd.sim.robot.PandaTaskSpace` assumes for the hand.

How these choices were found, with the measurements: docs/worlds.md#joint-space-execution-how-its-choices-were-found

Units are SI (m, rad, s, N, N m).

Joint trajectory
----------------
A plan's joint trajectory (:func:`joint_trajectory`) takes two passes per arm:

1. **Per-step damped least squares IK**, warm-started from the previous
   step's solution (``q_start`` for the first): iterate
   ``Δθ = Aᵀ (A Aᵀ + λ² I)⁻¹ e + N α g``, where ``A`` stacks the linear
   Jacobian rows and the angular rows scaled by ``rot_weight_m`` (from
   :meth:`PandaArms.jacobian`), ``e`` the position error and the scaled
   rotation-vector error (forward kinematics on the world's client with
   the joint states restored afterwards, see :class:`_ScratchKinematics`),
   ``λ = damping_m``, ``N = I − A⁺A`` the null-space projector and ``g`` a joint-limit repulsion active within
   ``limit_margin_rad`` of a URDF limit; the result is clipped to the
   limits.
2. **Smoothing**: ``gn_iters`` Gauss-Newton steps on
   ``Σ_t ||W (x̄_t − FK(θ_t))||² + (lever_m smooth_s³)² Σ_t ||d³θ/dt³||²``
   (jerk by third differences on ``t_s``; a small Levenberg-Marquardt
   term keeps each step local and pins θ_0 where the robot starts), each
   linearised at the current θ and followed by clipping to the limits.
   ``W`` weights the position rows by 1 and the rotation rows by
   ``rot_weight_m``; ``lever_m`` converts joint to end-effector motion (a
   typical Panda lever arm). For a task-space signal this is a low-pass
   ``1 / (1 + (ω smooth_s)⁶)`` with cut-off ``1/smooth_s`` rad/s (about
   10 Hz for the default 15 ms); a jerk rather than an acceleration
   penalty keeps the pass band flatter (fast reaches lag less) for the
   same suppression of per-sample jitter. ``smooth_s = 0`` skips the pass.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import pybullet as p
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from lfd.control import to_joint_space
from lfd.control.plan import ControllerPlan
from lfd.sim.pybullet_util import quat_error_rotvec
from lfd.sim.robot import PandaArms
from lfd.sim.world import World

log = logging.getLogger(__name__)

__all__ = [
    "PANDA_DEFAULT_KP",
    "PANDA_DEFAULT_KV",
    "DEFAULT_KP_PD",
    "DEFAULT_KV_PD",
    "DEFAULT_ROT_KP",
    "DEFAULT_ROT_KV",
    "JointPlan",
    "joint_limits",
    "joint_trajectory",
    "joint_plan",
    "execute_joint_plan",
    "joint_step",
    "UnreachableTarget",
    "panda_arms_of",
]


class UnreachableTarget(ValueError):
    """A plan's target lies outside the arm's workspace (beyond ``tol_m`` of the best IK solution)."""

    def __init__(self, message: str, error_m: float):
        super().__init__(message)
        self.error_m = float(error_m)


#: Franka Panda joint stiffness of libfranka's joint impedance example, N m/rad.
PANDA_DEFAULT_KP = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])
#: Franka Panda joint damping of libfranka's joint impedance example, N m s/rad.
PANDA_DEFAULT_KV = np.array([50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0])
#: Null-space / orientation PD stiffness Kθp,pd: 1 % of the defaults (paper 001, Sec. VI-D), N m/rad.
DEFAULT_KP_PD = 0.01 * PANDA_DEFAULT_KP
#: Null-space / orientation PD damping Kθv,pd: 1 % of the defaults, N m s/rad.
DEFAULT_KV_PD = 0.01 * PANDA_DEFAULT_KV
#: Rotational block K_R of the task stiffness, N m/rad: the orientation hold of
#: :class:`lfd.sim.robot.PandaTaskSpace` (the teachers' controller), 30 N m/rad.
DEFAULT_ROT_KP = 30.0
#: Rotational block D_R of the task damping, N m s/rad: critical for the hand's 0.05 kg m^2 at K_R.
DEFAULT_ROT_KV = 2.0 * float(np.sqrt(DEFAULT_ROT_KP * 0.05))


# ------------------------------------------------------------------------------------------
# kinematics helpers
# ------------------------------------------------------------------------------------------
def joint_limits(arms: PandaArms) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits (7,) rad of the arm joints, read from the URDF (``p.getJointInfo``)."""
    lo = np.empty(7)
    hi = np.empty(7)
    for i, j in enumerate(arms.ARM_JOINTS):
        info = p.getJointInfo(arms.ids[0], j, physicsClientId=arms.cid)
        lo[i], hi[i] = info[8], info[9]
    return lo, hi


class _ScratchKinematics:
    """Forward kinematics of ``arms`` at candidate joint angles, on the world's own client.

    :meth:`fk` resets the arm's joints to the candidate angles
    (``resetJointStatesMultiDof``) and reads the fingertip frame; on exit the
    positions and velocities of every joint of every arm (fingers included)
    are restored exactly (float64), so the simulation continues as if nothing
    happened (no step runs in between, so contacts are found again at the
    restored pose; the rope and constraints are untouched). Loading kinematic copies on a second client would cost a
    URDF load per call (~1 s) and ``getBasePositionAndOrientation`` reports
    the base's inertial frame, not its URDF frame. PyBullet reports link
    states in single precision (~1e-7 m here), far below the IK tolerances.
    """

    def __init__(self, arms: PandaArms):
        self.arms = arms
        self.cid = arms.cid
        self.ee = arms.EE_LINK
        self._saved = []
        for b in arms.ids:
            js = [
                j
                for j in range(p.getNumJoints(b, physicsClientId=self.cid))
                if p.getJointInfo(b, j, physicsClientId=self.cid)[2] != p.JOINT_FIXED
            ]
            st = p.getJointStates(b, js, physicsClientId=self.cid)
            self._saved.append((b, js, [s[0] for s in st], [s[1] for s in st]))
        self._arm_joints = list(arms.ARM_JOINTS)

    def fk(self, k: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fingertip position (3,) m and orientation (4,) xyzw of arm ``k`` at joint angles ``q`` (7,)."""
        b = self.arms.ids[k]
        p.resetJointStatesMultiDof(b, self._arm_joints, [[float(v)] for v in q], physicsClientId=self.cid)
        ls = p.getLinkState(b, self.ee, computeForwardKinematics=True, physicsClientId=self.cid)
        return np.asarray(ls[4]), np.asarray(ls[5])

    def close(self) -> None:
        """Restore the saved joint positions and velocities."""
        for b, js, q, qd in self._saved:
            for j, qj, vj in zip(js, q, qd):
                p.resetJointState(b, j, qj, vj, physicsClientId=self.cid)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _third_difference(t: np.ndarray) -> sp.csr_matrix:
    """Sparse (T-3, T) operator mapping samples on a (non-uniform) grid ``t`` to third derivatives (jerk)."""
    h = np.diff(t)
    h0, h1 = h[:-1], h[1:]
    rows = np.repeat(np.arange(t.size - 2), 3)
    cols = (np.arange(t.size - 2)[:, None] + np.arange(3)[None]).ravel()
    c = 2.0 / (h0 + h1)
    vals = np.stack([c / h0, -c * (1.0 / h0 + 1.0 / h1), c / h1], 1).ravel()
    D2 = sp.csr_matrix((vals, (rows, cols)), shape=(t.size - 2, t.size))  # second derivative at t[1:-1]
    tm = t[1:-1]
    D1 = sp.diags([-1.0 / np.diff(tm), 1.0 / np.diff(tm)], [0, 1], shape=(tm.size - 1, tm.size))
    return (D1 @ D2).tocsr()


# ------------------------------------------------------------------------------------------
# IK trajectory optimisation
# ------------------------------------------------------------------------------------------
def joint_trajectory(
    arms: PandaArms,
    pos_m,
    quat_xyzw,
    t_s,
    q_start,
    *,
    tol_m: float = 0.02,
    rot_weight_m: float = 0.2,
    smooth_s: float = 0.015,
    lever_m: float = 0.5,
    damping_m: float = 0.01,
    max_iters: int = 100,
    limit_margin_rad: float = 0.2,
    limit_gain: float = 0.05,
    gn_iters: int = 3,
    return_info: bool = False,
    smoothed_tol_m: float | None | str = "tol",
):
    """Joint trajectory reproducing an end-effector path within the joint limits (IK optimisation).

    Two passes per arm, IK then smoothing (module docstring, *Joint trajectory*).

    Parameters
    ----------
    arms : PandaArms
        The arms; forward kinematics is evaluated on their client, whose joint
        states are restored on return.
    pos_m : ndarray, shape (T, n_arms, 3)
        Target fingertip positions, m.
    quat_xyzw : ndarray, shape (T, n_arms, 4), or None
        Target orientations (x, y, z, w); ``None`` solves for positions only.
    t_s : ndarray, shape (T,)
        Strictly increasing times, s.
    q_start : ndarray, shape (n_arms, 7)
        Joint angles (rad) the first IK step starts from (the arm's current ones).
    tol_m : float
        Largest acceptable position error |FK(θ_t) − x̄_t|, m.
    rot_weight_m : float
        Weight of a 1 rad orientation error relative to 1 m of position error, m/rad.
    smooth_s, lever_m : float
        Smoothing time scale, s (0: no smoothing pass); lever arm from joint to task-space motion, m/rad.
    damping_m, max_iters : float, int
        DLS damping λ (m) and IK iterations per time step.
    limit_margin_rad, limit_gain : float
        Distance to a joint limit below which the null-space repulsion acts (rad), and its step
        at the limit (rad per iteration).
    gn_iters : int
        Gauss-Newton iterations of the smoothing pass.
    smoothed_tol_m : float, None or "tol"
        Largest acceptable error of the *smoothed* trajectory, m (default ``"tol"``: ``tol_m``).
        ``None`` reports it (``fk_error_m``) without raising: the smoothed trajectory is what the
        arm can follow, and a plan that jumps faster than the smoothing's band (a warped mean
        trajectory can) is followed with a lag, as a trajectory optimiser with a smoothness cost
        would return it; only targets the per-step IK cannot reach (outside the workspace) raise.
    return_info : bool
        Also return a dict with ``fk_error_m`` (T, n_arms) m, ``max_fk_error_m``,
        ``rot_error_rad`` (T, n_arms) (NaN without ``quat_xyzw``) and
        ``ik_iters`` (total IK iterations).

    Returns
    -------
    theta : ndarray, shape (T, n_arms, 7)
        Joint angles, rad, within the URDF limits (and ``info``, a dict, with ``return_info``).

    Raises
    ------
    ValueError
        On bad shapes, or when a target cannot be reached within ``tol_m`` (naming arm, time, error).
    """
    pos_m, quat, t_s, q_start = _checked_targets(arms, pos_m, quat_xyzw, t_s, q_start)
    T = pos_m.shape[0]
    prob = _IKProblem(arms, pos_m, quat, rot_weight_m)
    theta = np.empty((T, arms.n_arms, 7))
    total_iters = 0
    with _ScratchKinematics(arms) as sh:
        for k in range(arms.n_arms):
            theta[:, k], iters = _per_step_ik(
                sh, prob, k, q_start[k], t_s, tol_m, damping_m, max_iters, limit_margin_rad, limit_gain
            )
            total_iters += iters
            if smooth_s > 0 and T >= 4:
                theta[:, k] = _smooth(sh, prob, k, theta[:, k], t_s, lever_m * smooth_s**3, gn_iters)
        fk_err, rot_err = _tracking_errors(sh, prob, theta)
    _check_smoothed(fk_err, t_s, tol_m, smoothed_tol_m)
    log.info(
        "joint_trajectory: %d steps x %d arms, max FK error %.2e m, %d IK iterations",
        T,
        arms.n_arms,
        fk_err.max(),
        total_iters,
    )
    if return_info:
        return theta, {
            "fk_error_m": fk_err,
            "max_fk_error_m": float(fk_err.max()),
            "rot_error_rad": rot_err,
            "ik_iters": int(total_iters),
        }
    return theta


def _checked_targets(arms: PandaArms, pos_m, quat_xyzw, t_s, q_start):
    """The inputs of :func:`joint_trajectory` as float arrays of checked shapes, finite.

    Returns ``pos_m`` (T, n_arms, 3), ``quat`` (T, n_arms, 4) or None, ``t_s`` (T,) strictly
    increasing with T >= 2, and ``q_start`` (n_arms, 7).
    """
    pos_m = np.asarray(pos_m, float)
    t_s = np.asarray(t_s, float)
    if pos_m.ndim != 3 or pos_m.shape[1:] != (arms.n_arms, 3):
        raise ValueError(f"pos_m must have shape (T, {arms.n_arms}, 3), got {pos_m.shape}")
    T = pos_m.shape[0]
    if t_s.shape != (T,) or T < 2 or np.any(np.diff(t_s) <= 0):
        raise ValueError(f"t_s must be strictly increasing with shape ({T},), got shape {t_s.shape}")
    quat = None if quat_xyzw is None else np.asarray(quat_xyzw, float).reshape(T, arms.n_arms, 4)
    q_start = np.asarray(q_start, float).reshape(arms.n_arms, 7)
    for name, a in (("pos_m", pos_m), ("q_start", q_start)) + ((("quat_xyzw", quat),) if quat is not None else ()):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN/inf")
    return pos_m, quat, t_s, q_start


class _IKProblem:
    """Targets, task weights and joint limits of one :func:`joint_trajectory` call.

    ``n_rows`` = 3 (positions) or 6 (positions and orientations) task rows, weighted by
    ``W`` = (1, 1, 1[, rot_weight_m x 3]); ``lo``, ``hi`` (7,) rad are the URDF limits and ``lo_c``,
    ``hi_c`` the same 1e-4 rad inside them, the box every solution is clipped to.
    """

    def __init__(self, arms: PandaArms, pos_m: np.ndarray, quat: np.ndarray | None, rot_weight_m: float):
        self.arms = arms
        self.pos_m = pos_m
        self.quat = quat
        self.lo, self.hi = joint_limits(arms)
        eps = 1e-4
        self.lo_c, self.hi_c = self.lo + eps, self.hi - eps
        self.n_rows = 3 if quat is None else 6
        self.W = np.r_[np.ones(3), np.full(self.n_rows - 3, rot_weight_m)]

    def residual(self, sh: _ScratchKinematics, k: int, t: int, q: np.ndarray) -> np.ndarray:
        """Task error (n_rows,) of arm ``k`` at step ``t``, angles ``q``: position (m), then rotation vector (rad)."""
        x, qu = sh.fk(k, q)
        e = self.pos_m[t, k] - x
        if self.quat is not None:
            e = np.r_[e, quat_error_rotvec(self.quat[t, k], qu)]
        return e


def _dls_ik(
    sh: _ScratchKinematics,
    prob: _IKProblem,
    k: int,
    t: int,
    q: np.ndarray,
    damping_m: float,
    max_iters: int,
    limit_margin_rad: float,
    limit_gain: float,
) -> tuple[np.ndarray, int]:
    """Damped-least-squares IK of arm ``k`` at step ``t`` from ``q`` (see :func:`joint_trajectory`, pass 1).

    Returns the angles (7,) rad, clipped to ``[lo_c, hi_c]``, and the number of iterations run.
    """
    lo, hi, n_rows, W = prob.lo, prob.hi, prob.n_rows, prob.W
    for it in range(max_iters):
        e = prob.residual(sh, k, t, q)
        d_lo, d_hi = q - lo, hi - q
        g = np.clip(limit_margin_rad - d_lo, 0, None) - np.clip(limit_margin_rad - d_hi, 0, None)
        g /= limit_margin_rad
        # converged on the task; near a limit, take at least one null-space step first
        if np.linalg.norm(e[:3]) < 1e-5 and (n_rows == 3 or np.linalg.norm(e[3:]) < 1e-4) and (it > 0 or not g.any()):
            break
        J = prob.arms.jacobian(k, q)[:n_rows]
        A = W[:, None] * J
        We = W * e
        AAt = A @ A.T
        dq = A.T @ np.linalg.solve(AAt + damping_m**2 * np.eye(n_rows), We)
        if g.any():
            N = np.eye(7) - np.linalg.pinv(A) @ A
            dq += N @ (limit_gain * g)
        step = np.abs(dq).max()
        if step > 0.2:
            dq *= 0.2 / step
        q = np.clip(q + dq, prob.lo_c, prob.hi_c)
        if step < 1e-9:
            break
    return q, it + 1


def _per_step_ik(
    sh: _ScratchKinematics,
    prob: _IKProblem,
    k: int,
    q0: np.ndarray,
    t_s: np.ndarray,
    tol_m: float,
    damping_m: float,
    max_iters: int,
    limit_margin_rad: float,
    limit_gain: float,
) -> tuple[np.ndarray, int]:
    """Pass 1 of :func:`joint_trajectory` for arm ``k``: :func:`_dls_ik` at every step, warm-started.

    Starts from ``q0`` (7,) clipped into the limits; refuses the plan (:class:`UnreachableTarget`) at
    the first step whose position error exceeds ``tol_m``. Returns the angles (T, 7) rad and the
    total number of IK iterations.
    """
    T = t_s.size
    theta = np.empty((T, 7))
    total_iters = 0
    q = np.clip(q0, prob.lo_c, prob.hi_c)
    for t in range(T):
        q, iters = _dls_ik(sh, prob, k, t, q, damping_m, max_iters, limit_margin_rad, limit_gain)
        total_iters += iters
        err = float(np.linalg.norm(prob.residual(sh, k, t, q)[:3]))
        if err > tol_m:
            raise UnreachableTarget(
                f"joint_trajectory: target of arm {k} at t={t_s[t]:.3f} s is unreachable: "
                f"IK position error {err:.4f} m > tol_m={tol_m} m (target {np.round(prob.pos_m[t, k], 4).tolist()} "
                f"m); move the target into the Panda's workspace (~0.85 m from its base) or raise tol_m",
                err,
            )
        theta[t] = q
    return theta, total_iters


def _tracking_errors(sh: _ScratchKinematics, prob: _IKProblem, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position errors |FK(θ_t) − x̄_t| (T, n_arms) m and rotation errors (T, n_arms) rad (NaN without orientations)."""
    T, n_arms = theta.shape[:2]
    fk_err = np.empty((T, n_arms))
    rot_err = np.full((T, n_arms), np.nan)
    for k in range(n_arms):
        for t in range(T):
            e = prob.residual(sh, k, t, theta[t, k])
            fk_err[t, k] = np.linalg.norm(e[:3])
            if prob.quat is not None:
                rot_err[t, k] = np.linalg.norm(e[3:])
    return fk_err, rot_err


def _check_smoothed(fk_err: np.ndarray, t_s: np.ndarray, tol_m: float, smoothed_tol_m: float | None | str) -> None:
    """Refuse (:class:`UnreachableTarget`) or report a smoothed trajectory that lags its targets.

    ``smoothed_tol_m`` ``"tol"`` means ``tol_m``; ``None`` only logs a warning when the worst error
    exceeds ``tol_m`` (see :func:`joint_trajectory`).
    """
    worst = np.unravel_index(int(np.argmax(fk_err)), fk_err.shape)
    s_tol = tol_m if isinstance(smoothed_tol_m, str) and smoothed_tol_m == "tol" else smoothed_tol_m
    if s_tol is None and fk_err[worst] > tol_m:
        log.warning(
            "joint_trajectory: the smoothed trajectory of arm %d lags its target at t=%.3f s by %.4f m "
            "(the plan moves faster than the smoothing band there); executed as smoothed",
            worst[1],
            t_s[worst[0]],
            fk_err[worst],
        )
    if s_tol is not None and fk_err[worst] > s_tol:
        raise UnreachableTarget(
            f"joint_trajectory: target of arm {worst[1]} at t={t_s[worst[0]]:.3f} s is unreachable after "
            f"smoothing: position error {fk_err[worst]:.4f} m > {s_tol} m; lower smooth_s or raise tol_m",
            fk_err[worst],
        )


def _smooth(
    sh: _ScratchKinematics,
    prob: _IKProblem,
    k: int,
    th: np.ndarray,
    t_s: np.ndarray,
    jerk_scale: float,
    gn_iters: int,
) -> np.ndarray:
    """Pass 2 of :func:`joint_trajectory`: Gauss-Newton smoothing of arm ``k``'s joint trajectory ``th`` (T, 7) rad.

    ``jerk_scale`` = ``lever_m smooth_s³`` (m s³/rad) weighs the third differences against the task error.
    """
    arms, residual, W, n_rows, lo_c, hi_c = prob.arms, prob.residual, prob.W, prob.n_rows, prob.lo_c, prob.hi_c
    T = th.shape[0]
    D = _third_difference(t_s) * jerk_scale  # (m s^3 / rad) * rad/s^3 -> m
    S = sp.kron(D.T @ D, sp.identity(7), format="csr")
    lm = np.full(T, 1e-6)
    lm[0] = 1e3  # pin θ_0 (the robot starts there)
    L = sp.diags(np.repeat(lm, 7))
    th = th.copy()
    for _ in range(gn_iters):
        blocks, rhs = [], np.empty(T * 7)
        for t in range(T):
            e = residual(sh, k, t, th[t])
            A = W[:, None] * arms.jacobian(k, th[t])[:n_rows]
            blocks.append(A.T @ A)
            rhs[7 * t : 7 * t + 7] = A.T @ (W * e)
        H = sp.block_diag(blocks, format="csr") + S + L
        rhs -= S @ th.ravel()
        delta = spla.spsolve(H.tocsc(), rhs).reshape(T, 7)
        th = np.clip(th + delta, lo_c, hi_c)
    return th


# ------------------------------------------------------------------------------------------
# joint plan
# ------------------------------------------------------------------------------------------
@dataclass
class JointPlan:
    """A task-space plan converted to joint space (Sec. VI-D).

    Attributes
    ----------
    t_s : ndarray, shape (T,)
        Plan times, s.
    theta : ndarray, shape (T, n_arms, 7)
        Planned joint angles θ_t, rad.
    thetad : ndarray, shape (T, n_arms, 7)
        Planned joint velocities θ̇_t (``np.gradient`` of θ over ``t_s``), rad/s.
    Kp_theta : ndarray, shape (T, n_arms, 7, 7)
        Joint stiffness ``Jvᵀ Kp_t Jv + Jωᵀ K_R Jω + Kθp,pd`` at θ_t, N m/rad.
    Kv_theta : ndarray, shape (T, n_arms, 7, 7)
        Joint damping ``Jvᵀ Kv_t Jv + Jωᵀ D_R Jω + Kθv,pd`` at θ_t, N m s/rad.
    force_N : ndarray, shape (T, n_arms, 3)
        Task-space feed-forward force ū_t, N (mapped by ``J(θ)ᵀ`` at execution).
    grip : ndarray, shape (T, n_arms), int
        Gripper commands.
    stage : ndarray, shape (T,), int
        Stage indices.
    fk_error_m : ndarray, shape (T, n_arms)
        |FK(θ_t) − x̄_t|, m.
    jacobian : ndarray, shape (T, n_arms, 3, 7)
        Linear fingertip Jacobians ``J(θ_t)``, m/rad.
    """

    t_s: np.ndarray
    theta: np.ndarray
    thetad: np.ndarray
    Kp_theta: np.ndarray
    Kv_theta: np.ndarray
    force_N: np.ndarray
    grip: np.ndarray
    stage: np.ndarray
    fk_error_m: np.ndarray
    jacobian: np.ndarray

    @property
    def max_fk_error_m(self) -> float:
        """Largest |FK(θ_t) − x̄_t| over time and arms, m."""
        return float(np.max(self.fk_error_m))


def panda_arms_of(world: World) -> PandaArms:
    """The :class:`PandaArms` of ``world``'s robot; ``ValueError`` unless the world runs in ``mode: panda``."""
    arms = getattr(world.robot, "arms", None)
    if not isinstance(arms, PandaArms):
        raise ValueError(
            f"joint-space execution needs Franka Panda arms, but {type(world).__name__}'s robot is "
            f"{type(world.robot).__name__}: build the world with params {{'mode': 'panda'}} (mode: panda)"
        )
    return arms


def _jacobians(arms: PandaArms, theta: np.ndarray) -> np.ndarray:
    """Geometric fingertip Jacobians (T, n_arms, 6, 7) at the planned angles ``theta`` (T, n_arms, 7):
    linear rows (m/rad), then angular rows (rad/rad)."""
    T, n = theta.shape[:2]
    J6 = np.empty((T, n, 6, 7))
    for t in range(T):
        for k in range(n):
            J6[t, k] = arms.jacobian(k, theta[t, k])
    return J6


def _joint_gains(J6, Kp, Kv, kp_pd, kv_pd, rot_kp: float, rot_kv: float) -> tuple[np.ndarray, np.ndarray]:
    """Joint gains ``Kθ_t = Jᵀ diag(K_t, k_R I) J + Kθ,pd`` (Sec. VI-D), each (T, n_arms, 7, 7).

    ``J6`` (T, n_arms, 6, 7) from :func:`_jacobians`, ``Kp``, ``Kv`` (T, n_arms, 3, 3) the task
    position gains (N/m, N s/m), ``rot_kp``, ``rot_kv`` the orientation block (N m/rad, N m s/rad),
    ``kp_pd``, ``kv_pd`` the joint PD gains, through :func:`lfd.control.to_joint_space` per arm.
    """
    T, n = J6.shape[:2]
    Kp6 = np.zeros((T, n, 6, 6))
    Kv6 = np.zeros((T, n, 6, 6))
    Kp6[..., :3, :3], Kv6[..., :3, :3] = Kp, Kv
    Kp6[..., 3:, 3:], Kv6[..., 3:, 3:] = float(rot_kp) * np.eye(3), float(rot_kv) * np.eye(3)
    Kp_theta = np.empty((T, n, 7, 7))
    Kv_theta = np.empty((T, n, 7, 7))
    for k in range(n):
        Kp_theta[:, k], Kv_theta[:, k] = to_joint_space(Kp6[:, k], Kv6[:, k], J6[:, k], kp_pd, kv_pd)  # Sec. VI-D
    return Kp_theta, Kv_theta


def joint_plan(
    world: World,
    plan: ControllerPlan,
    kp_pd=DEFAULT_KP_PD,
    kv_pd=DEFAULT_KV_PD,
    rot_kp: float = DEFAULT_ROT_KP,
    rot_kv: float = DEFAULT_ROT_KV,
    **ik_kw,
) -> JointPlan:
    """Convert a task-space plan into a joint-space impedance plan for ``world``'s Panda arms.

    θ_t comes from :func:`joint_trajectory` started at the arms' current joint
    angles, with the plan's ``quat_xyzw`` as orientation targets, else the
    robot's ``quat_des`` (fingers down); θ̇_t = ``np.gradient(θ, t_s)``; the
    gains follow Sec. VI-D, ``Kθp_t = J(θ_t)ᵀ Kp_t J(θ_t) + Kθp,pd`` and
    ``Kθv_t = J(θ_t)ᵀ Kv_t J(θ_t) + Kθv,pd``, computed per arm by
    :func:`lfd.control.to_joint_space` with the 6x7 geometric Jacobian and the
    6x6 task gains ``diag(Kp_t, rot_kp I)``, ``diag(Kv_t, rot_kv I)`` (the
    orientation block: see the module docstring).

    Parameters
    ----------
    world : World
        A world in ``mode: panda`` (its robot a :class:`~lfd.sim.robot.PandaTaskSpace`).
    plan : ControllerPlan
        Task-space plan (T samples).
    kp_pd : float or ndarray, shape (7,) or (7, 7)
        Joint PD stiffness Kθp,pd, N m/rad (default :data:`DEFAULT_KP_PD`, 1 % of the Panda defaults).
    kv_pd : float or ndarray, shape (7,) or (7, 7)
        Joint PD damping Kθv,pd, N m s/rad (default :data:`DEFAULT_KV_PD`).
    rot_kp : float
        Orientation stiffness K_R, N m/rad (default :data:`DEFAULT_ROT_KP`; 0: positions only).
    rot_kv : float
        Orientation damping D_R, N m s/rad (default :data:`DEFAULT_ROT_KV`).
    **ik_kw
        Passed to :func:`joint_trajectory` (``tol_m``, ``smooth_s``, ...).

    Returns
    -------
    JointPlan
    """
    arms = panda_arms_of(world)
    n = arms.n_arms
    if plan.n_arms != n:
        raise ValueError(f"plan has {plan.n_arms} arms, the world's robot has {n}")
    T = plan.t_s.size
    if plan.quat_xyzw is not None:
        quat = plan.quat_xyzw
    else:
        quat = np.broadcast_to(np.asarray(world.robot.quat_des, float).reshape(1, n, 4), (T, n, 4))
    q_start, _ = arms.joint_state()
    ik_kw.setdefault("smoothed_tol_m", None)  # a plan is refused only for targets outside the workspace
    theta, info = joint_trajectory(arms, plan.pos_m, quat, plan.t_s, q_start, return_info=True, **ik_kw)
    thetad = np.gradient(theta, plan.t_s, axis=0)
    if not (np.isfinite(rot_kp) and rot_kp >= 0 and np.isfinite(rot_kv) and rot_kv >= 0):
        raise ValueError(f"rot_kp and rot_kv must be finite and >= 0 (N m/rad, N m s/rad), got {rot_kp}, {rot_kv}")
    J6 = _jacobians(arms, theta)
    Kp_theta, Kv_theta = _joint_gains(J6, plan.Kp, plan.Kv, kp_pd, kv_pd, rot_kp, rot_kv)
    return JointPlan(
        plan.t_s.copy(),
        theta,
        thetad,
        Kp_theta,
        Kv_theta,
        plan.force_N.copy(),
        plan.grip.copy(),
        plan.stage.copy(),
        info["fk_error_m"],
        J6[:, :, :3].copy(),
    )


# ------------------------------------------------------------------------------------------
# execution
# ------------------------------------------------------------------------------------------
def _hold_pose(
    world: World, plan: ControllerPlan, record_every: int, settle_after_s: float | None = None
) -> dict[str, np.ndarray]:
    """Hold the arms' current joint angles (the Panda's default joint impedance) for the plan's duration
    and the post-plan hold ``settle_after_s`` (as :func:`execute_joint_plan`), recording both."""
    from lfd.sim.world import Recorder, settle_steps

    arms = panda_arms_of(world)
    q0, _ = arms.joint_state()
    recorder = Recorder(world)
    n_steps = int(round(plan.duration_s / world.dt)) + 1 + settle_steps(world, settle_after_s)
    zero = np.zeros_like(q0)
    for i in range(n_steps):
        arms.step(q0, zero, zero, PANDA_DEFAULT_KP, PANDA_DEFAULT_KV)
        world.post_step(i)
        if i % world.check_every == 0:
            world.check()
        if i % record_every == 0:
            recorder.sample(i * world.dt, 0)
    return recorder.channels()


def joint_step(world: World, arms: PandaArms, i: int, theta, thetad, force_N, Kp, Kv, u_ff: np.ndarray) -> None:
    """One physics step of the joint-space law ``τ = Kp (θ_t − θ) + Kv (θ̇_t − θ̇) + J(θ)ᵀ f`` and the world's hooks.

    ``f`` = ``force_N`` (n_arms, 3) N plus the arms' held-payload support (:attr:`PandaArms.support_force_N`),
    mapped by the linear Jacobian at the *observed* angles into ``u_ff`` (n_arms, 7), a work buffer. Then
    ``world.handle_slips``, ``world.post_step(i)`` and, every ``world.check_every`` steps, ``world.check``.
    Shared by :func:`execute_joint_plan` and :func:`lfd.sim.replay.replay_joint_trajectory`.
    """
    f = np.asarray(force_N, float) + arms.support_force_N  # a held payload's weight is part of the arm's model
    if np.any(f):
        q, _ = arms.joint_state()
        for k in range(arms.n_arms):
            u_ff[k] = arms.jacobian(k, q[k])[:3].T @ f[k]  # J(θ)ᵀ ū_t at the observed θ
    else:
        u_ff[:] = 0.0
    arms.step(theta, thetad, u_ff, Kp, Kv)
    world.handle_slips()
    world.post_step(i)
    if i % world.check_every == 0:
        world.check()


def execute_joint_plan(
    world: World,
    plan: ControllerPlan,
    record_every: int = 10,
    grip_default: int | None = None,
    jplan: JointPlan | None = None,
    settle_after_s: float | None = None,
    **kw,
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Run ``plan`` on ``world``'s Panda arms by joint-space impedance (Sec. VI-D) and record it.

    Same contract as :func:`lfd.sim.world.execute_plan` (grasp on the rising
    grip edge, release on the falling edge, ``world.post_step`` after every
    step, ``world.check`` every ``world.check_every`` steps, the same recorded
    channels and info keys), but every physics step applies::

        τ = Kθp_t (θ_t − θ) + Kθv_t (θ̇_t − θ̇) + J(θ)ᵀ ū_t      (+ g(θ))

    through ``world.robot.arms.step(θ_t, θ̇_t, J(θ)ᵀ ū_t, Kθp_t, Kθv_t)``
    with ``J(θ)`` the linear Jacobian at the observed angles. θ_t, θ̇_t and
    the gains are interpolated linearly from the plan times to the physics
    rate; ū_t, grip and stage come from ``plan.sample`` as in ``execute_plan``.
    After the plan's last sample the arms hold it for ``settle_after_s`` (θ_T with θ̇ = 0, the
    gains Kθp_T, Kθv_T, the force ū_T and the grip of the last sample), recorded, as in
    :func:`lfd.sim.world.execute_plan`; the metrics are read after the hold.

    Parameters
    ----------
    world : World
        A freshly built world in ``mode: panda``.
    plan : ControllerPlan
        Task-space commands.
    record_every : int
        Record one sample every this many physics steps.
    grip_default : None
        Unused; accepted for signature compatibility with ``execute_plan``.
    jplan : JointPlan, optional
        A precomputed :func:`joint_plan` of ``plan`` for this world (else computed here).
    settle_after_s : float, optional
        Duration of the post-plan hold, s (default ``COMMON["settle_after_s"]``, :mod:`lfd.sim.params`).
    **kw
        Passed to :func:`joint_plan` (``kp_pd``, ``kv_pd``, IK options).

    Returns
    -------
    channels : dict
        ``t_s, pos_m, quat_xyzw, force_N, torque_Nm, stage, grip`` (see
        :func:`lfd.sim.world.demo_schema`).
    info : dict
        ``steps`` (plan and hold), ``plan_steps``, ``hold_steps``, ``wall_s``, ``steps_per_s`` (of the
        physics loop, excluding the IK). When the plan cannot be planned (a target outside the
        workspace, :class:`UnreachableTarget`), the arms hold their pose instead (for the plan's
        duration and the hold) and ``info`` has ``unreachable`` = 1 and ``max_fk_error_m``.
    """
    robot = world.robot
    arms = panda_arms_of(world)
    if plan.n_arms != robot.n_arms:
        raise ValueError(f"plan has {plan.n_arms} arms, the world's robot has {robot.n_arms}")
    try:
        jp = joint_plan(world, plan, **kw) if jplan is None else jplan
    except UnreachableTarget as exc:
        return _refuse_plan(world, plan, record_every, settle_after_s, exc)
    if jp.theta.shape[:2] != (plan.t_s.size, robot.n_arms):
        raise ValueError(f"jplan.theta has shape {jp.theta.shape}, expected ({plan.t_s.size}, {robot.n_arms}, 7)")
    from lfd.sim.world import settle_steps

    n_steps = int(round(plan.duration_s / world.dt)) + 1
    n_hold = settle_steps(world, settle_after_s)
    ch, wall = _run_joint_plan(world, arms, plan, jp, n_steps, n_hold, record_every)
    total = n_steps + n_hold
    return ch, {
        "steps": total,
        "plan_steps": n_steps,
        "hold_steps": n_hold,
        "wall_s": wall,
        "steps_per_s": total / max(wall, 1e-9),
        "unreachable": 0.0,
        "max_fk_error_m": jp.max_fk_error_m,
    }


def _refuse_plan(
    world: World, plan: ControllerPlan, record_every: int, settle_after_s: float | None, exc: UnreachableTarget
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """The outcome of a plan that cannot be planned: the arms hold their pose (:func:`_hold_pose`).

    A physical outcome, not a crash: the planner finds no joint trajectory that reaches the plan (a
    target beyond the arm's workspace), so the robot refuses it and holds its pose, as a real robot
    whose trajectory optimiser fails would; the episode's metrics are the scene's own.
    """
    log.warning("%s -- the arms hold their pose (plan refused)", exc)
    ch = _hold_pose(world, plan, record_every, settle_after_s)
    return ch, {"steps": 0, "wall_s": 0.0, "steps_per_s": 0.0, "unreachable": 1.0, "max_fk_error_m": exc.error_m}


def _interpolation(t_plan: np.ndarray, t_sim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation from the plan times ``t_plan`` (T,) to ``t_sim`` (n,) s.

    Returns ``i0`` (n,) int, the plan sample before each physics step (within ``[0, T-2]``), and
    ``w`` (n,) in [0, 1], the weight of sample ``i0 + 1``.
    """
    i0 = np.clip(np.searchsorted(t_plan, t_sim, side="right") - 1, 0, t_plan.size - 2)
    w = np.clip((t_sim - t_plan[i0]) / (t_plan[i0 + 1] - t_plan[i0]), 0.0, 1.0)
    return i0, w


def _setpoint(jp: JointPlan, a: int, wb: float, moving: bool):
    """θ_t, θ̇_t (0 when not ``moving``), Kθp_t, Kθv_t at weight ``wb`` between plan samples ``a`` and ``a + 1``."""
    b = a + 1
    wa = 1.0 - wb
    th = wa * jp.theta[a] + wb * jp.theta[b]
    thd = wa * jp.thetad[a] + wb * jp.thetad[b] if moving else np.zeros_like(th)
    Kp = wa * jp.Kp_theta[a] + wb * jp.Kp_theta[b]
    Kv = wa * jp.Kv_theta[a] + wb * jp.Kv_theta[b]
    return th, thd, Kp, Kv


def _run_joint_plan(
    world: World, arms: PandaArms, plan: ControllerPlan, jp: JointPlan, n_steps: int, n_hold: int, record_every: int
) -> tuple[dict[str, np.ndarray], float]:
    """The physics loop of :func:`execute_joint_plan`: ``n_steps`` along the plan, then ``n_hold`` holding its
    last sample; returns the recorded channels and the loop's wall time, s."""
    from lfd.sim.world import Recorder

    robot = world.robot
    t_sim = np.arange(n_steps) * world.dt
    P = plan.sample(t_sim)
    i0, w = _interpolation(jp.t_s, t_sim)
    recorder = Recorder(world)
    u_ff = np.zeros((robot.n_arms, 7))
    t0 = time.perf_counter()
    for i in range(n_steps + n_hold):
        j = min(i, n_steps - 1)  # past the plan: hold its last sample
        recorder.update_grips(P.grip[j], i * world.dt)
        if P.quat_xyzw is not None and hasattr(robot, "quat_des"):
            robot.quat_des = P.quat_xyzw[j]
        th, thd, Kp, Kv = _setpoint(jp, i0[j], w[j], i < n_steps)
        joint_step(world, arms, i, th, thd, P.force_N[j], Kp, Kv, u_ff)
        if i % record_every == 0:
            recorder.sample(i * world.dt, P.stage[j])
    world.check()
    wall = time.perf_counter() - t0
    return recorder.channels(), wall
