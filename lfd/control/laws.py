"""Control laws on plain arrays (paper 001, Sec. VI; the worlds of :mod:`lfd.sim` call them).

:func:`impedance_law` is the variable-impedance law, eq. (2)'s mean ``Kp (q̄ - q) + Kv (q̄d - qd) + ū``,
in task space (a hand's force) or in joint space (an arm's torque); :func:`stable_pd_force` is its
stable-PD form for a point mass (Tan et al. 2011: the PD term at the predicted next state), and
:func:`limit_norm` the force limit of an arm. :func:`task_space_torque` maps a task-space force and
moment to joint torques by the Jacobian transpose with a null-space posture term, and
:func:`joint_torque` is the joint-space law of Sec. VI-D with the joint gains of
:func:`lfd.control.gains.to_joint_space`. numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["impedance_law", "stable_pd_force", "limit_norm", "clip_torque", "task_space_torque", "joint_torque"]


def impedance_law(Kp, Kv, q_des, q, qd_des, qd, u_ff) -> np.ndarray:
    """The variable-impedance law for one arm (eq. (2), mean): ``Kp (q_des - q) + Kv (qd_des - qd) + u_ff``.

    Parameters
    ----------
    Kp, Kv : ndarray, shape (d, d)
        Stiffness and damping (N/m and N s/m in task space, N m/rad and N m s/rad in joint space).
    q_des, q : ndarray, shape (d,)
        Desired and current pose (m or rad).
    qd_des, qd : ndarray, shape (d,)
        Desired and current velocity.
    u_ff : ndarray, shape (d,)
        Feed-forward force (N) or torque (N m).

    Returns
    -------
    ndarray, shape (d,)
    """
    return Kp @ (q_des - q) + Kv @ (qd_des - qd) + u_ff  # eq. (2)


def stable_pd_force(Kp, Kv, q_des, q, qd_des, qd, u_ff, dt: float, mass: float) -> np.ndarray:
    """Stable-PD force on point masses (Tan, Liu and Turk 2011): the PD term at the predicted
    next state, ``(I + Kv dt / m)^-1 [Kp (q_des - q - dt qd) + Kv (qd_des - qd)] + u_ff``.

    Parameters
    ----------
    Kp, Kv : ndarray, shape (n_arms, d, d)
        Stiffness (N/m) and damping (N s/m).
    q_des, q, qd_des, qd, u_ff : ndarray, shape (n_arms, d)
        Desired and current positions (m), velocities (m/s) and feed-forward forces (N).
    dt : float
        Time step, s.
    mass : float
        Mass of each hand, kg.

    Returns
    -------
    F : ndarray, shape (n_arms, d)
        Force to apply, N.
    """
    pd = np.einsum("nij,nj->ni", Kp, q_des - q - dt * qd) + np.einsum("nij,nj->ni", Kv, qd_des - qd)
    A = np.eye(Kv.shape[-1])[None] + Kv * (dt / mass)
    return np.linalg.solve(A, pd[..., None])[..., 0] + u_ff


def limit_norm(F, max_norm: float) -> tuple[np.ndarray, np.ndarray]:
    """Scale each row of ``F`` (n_arms, d) whose norm exceeds ``max_norm`` back onto it (an arm's
    force limit: it stalls). Returns the limited forces and which rows were limited."""
    F = np.array(F, float)
    mag = np.linalg.norm(F, axis=1)
    over = mag > max_norm
    if np.any(over):
        F[over] *= (max_norm / mag[over])[:, None]
    return F, over


def clip_torque(tau, tau_max) -> tuple[np.ndarray, bool]:
    """Clip joint torques to the motors' limits ``±tau_max``; also says whether any was clipped."""
    over = np.abs(tau) > tau_max
    if np.any(over):
        return np.clip(tau, -tau_max, tau_max), True
    return tau, False


def task_space_torque(J, f, m, q, q0, k_null: float) -> np.ndarray:
    """Joint torques of a task-space force and moment with a null-space posture term (Sec. VI-D)::

        tau = J_vᵀ f + J_wᵀ m + N k_null (q0 - q),   N = I - Jᵀ (J⁺)ᵀ

    Parameters
    ----------
    J : ndarray, shape (6, n_joints)
        Geometric Jacobian (linear rows first).
    f, m : ndarray, shape (3,)
        Force (N) and moment (N m) at the end effector.
    q, q0 : ndarray, shape (n_joints,)
        Current and posture joint angles, rad.
    k_null : float
        Posture stiffness, N m/rad.
    """
    Jp = np.linalg.pinv(J)
    N = np.eye(J.shape[1]) - J.T @ Jp.T
    return J[:3].T @ f + J[3:].T @ m + N @ (k_null * (q0 - q))


def joint_torque(
    theta,
    thetad,
    *,
    theta_ref,
    thetad_ref,
    kp_theta,
    kv_theta,
    jacobian,
    u_ref,
) -> np.ndarray:
    """Joint torque of the variable-impedance law (Sec. VI-D).

    ``f_t = Kθp_t (θ_t - θ) + Kθv_t (θ̇_t - θ̇) + J(θ)^T ū_t``.
    Leading batch axes (e.g. time) broadcast.

    Parameters
    ----------
    theta, thetad : ndarray, shape (..., n_joints)
        Observed joint angles (rad) and velocities (rad/s).
    theta_ref, thetad_ref : ndarray, shape (..., n_joints)
        Planned joint angles θ_t and velocities θ̇_t.
    kp_theta, kv_theta : ndarray, shape (..., n_joints, n_joints)
        Joint gains from :func:`lfd.control.gains.to_joint_space`.
    jacobian : ndarray, shape (..., d, n_joints)
        End-effector Jacobian at the observed angles ``J(θ)``.
    u_ref : ndarray, shape (..., d)
        Feed-forward force ``ū_t``, N.

    Returns
    -------
    tau : ndarray, shape (..., n_joints)
        Joint torques, N m.
    """
    arrs = {}
    for name, v in (
        ("theta", theta),
        ("thetad", thetad),
        ("theta_ref", theta_ref),
        ("thetad_ref", thetad_ref),
        ("kp_theta", kp_theta),
        ("kv_theta", kv_theta),
        ("jacobian", jacobian),
        ("u_ref", u_ref),
    ):
        a = np.asarray(v, dtype=float)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or infinite values")
        arrs[name] = a
    n = arrs["theta"].shape[-1] if arrs["theta"].ndim else 0
    for name in ("thetad", "theta_ref", "thetad_ref"):
        if arrs[name].shape[-1:] != (n,):
            raise ValueError(f"{name} must end in n_joints={n}, got shape {arrs[name].shape}")
    for name in ("kp_theta", "kv_theta"):
        if arrs[name].shape[-2:] != (n, n):
            raise ValueError(f"{name} must end in ({n}, {n}), got shape {arrs[name].shape}")
    Jm = arrs["jacobian"]
    if Jm.ndim < 2 or Jm.shape[-1] != n:
        raise ValueError(f"jacobian must have shape (..., d, {n}), got shape {Jm.shape}")
    if arrs["u_ref"].shape[-1:] != Jm.shape[-2:-1]:
        raise ValueError(f"u_ref must end in d={Jm.shape[-2]} (rows of jacobian), got shape {arrs['u_ref'].shape}")
    mv = lambda M, x: np.einsum("...ij,...j->...i", M, x)  # noqa: E731
    return (
        mv(arrs["kp_theta"], arrs["theta_ref"] - arrs["theta"])
        + mv(arrs["kv_theta"], arrs["thetad_ref"] - arrs["thetad"])
        + np.einsum("...ji,...j->...i", Jm, arrs["u_ref"])  # J(θ)^T ū_t
    )
