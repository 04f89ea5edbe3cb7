"""Gain matrices: broadcasting a gain to every arm and step, PD matrices, and the joint-space
gains of a task-space plan (paper 001, Sec. VI-D). numpy only."""

from __future__ import annotations

import numpy as np

__all__ = ["as_gain_matrix", "pd_matrix", "to_joint_space"]


def as_gain_matrix(K, n_arms: int, dim: int, T: int | None = None) -> np.ndarray:
    """Broadcast a scalar, (dim,), (dim,dim), (n_arms,dim,dim) gain to full shape.

    Returns shape ``(n_arms, dim, dim)`` or, with ``T``, ``(T, n_arms, dim, dim)``.
    """
    K = np.asarray(K, float)
    lead = () if T is None else (T,)
    if K.ndim == 0:
        out = np.broadcast_to(K * np.eye(dim), lead + (n_arms, dim, dim))
    elif K.shape == (dim,):
        out = np.broadcast_to(np.diag(K), lead + (n_arms, dim, dim))
    elif K.shape[-2:] == (dim, dim):
        out = np.broadcast_to(K, lead + (n_arms, dim, dim))
    else:
        raise ValueError(f"gain of shape {K.shape} cannot be broadcast to {lead + (n_arms, dim, dim)}")
    return np.array(out, float)


def pd_matrix(k, n: int, name: str) -> np.ndarray:
    """A PD gain as an ``(n, n)`` matrix: a scalar (times the identity), a diagonal ``(n,)`` or a
    full ``(n, n)``; non-finite values and negative diagonal gains are refused, naming ``name``."""
    a = np.asarray(k, dtype=float)
    if a.ndim == 0:
        m = float(a) * np.eye(n)
    elif a.shape == (n,):
        m = np.diag(a)
    elif a.shape == (n, n):
        m = a.copy()
    else:
        raise ValueError(f"{name} must be a scalar, shape ({n},) or ({n}, {n}), got shape {a.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{name} contains NaN or infinite values")
    if np.any(np.diag(m) < 0):
        raise ValueError(f"{name} must have non-negative diagonal gains, got {np.diag(m)}")
    return m


def to_joint_space(Kp, Kv, jacobians, kp_pd, kv_pd) -> tuple[np.ndarray, np.ndarray]:
    """Joint-space gains along a trajectory (paper 001, Sec. VI-D).

    ``Kθp_t = J(θ_t)ᵀ Kp_t J(θ_t) + Kθp,pd`` and ``Kθv_t = J(θ_t)ᵀ Kv_t J(θ_t) + Kθv,pd``, where
    ``Kθ·,pd`` are low PD gains (the paper uses 1 % of the robot's defaults) that keep the robot
    moving in the null space of ``J``.

    Parameters
    ----------
    Kp, Kv : ndarray, shape (T, d, d)
        Task-space stiffness (N/m) and damping (N s/m) along the trajectory.
    jacobians : ndarray, shape (T, d, n_joints)
        End-effector Jacobians at the planned joint angles θ_t (m/rad).
    kp_pd : float or ndarray of shape (n_joints,) or (n_joints, n_joints)
        Joint PD position gains, N m/rad.
    kv_pd : float or ndarray of shape (n_joints,) or (n_joints, n_joints)
        Joint PD velocity gains, N m s/rad.

    Returns
    -------
    Kp_theta : ndarray, shape (T, n_joints, n_joints)
        Joint stiffness, N m/rad.
    Kv_theta : ndarray, shape (T, n_joints, n_joints)
        Joint damping, N m s/rad.
    """
    Kp = np.asarray(Kp, dtype=float)
    Kv = np.asarray(Kv, dtype=float)
    if Kp.ndim != 3 or Kp.shape[1] != Kp.shape[2] or Kv.shape != Kp.shape:
        raise ValueError(f"Kp and Kv must have the same shape (T, d, d), got {Kp.shape} and {Kv.shape}")
    T, d = Kp.shape[:2]
    J = np.asarray(jacobians, dtype=float)
    if J.ndim != 3 or J.shape[0] != T or J.shape[1] != d:
        raise ValueError(f"jacobians must have shape (T={T}, d={d}, n_joints), got shape {J.shape}")
    if not np.all(np.isfinite(J)):
        raise ValueError("jacobians contain NaN or infinite values")
    n = J.shape[2]
    Kpd = pd_matrix(kp_pd, n, "kp_pd")
    Kvd = pd_matrix(kv_pd, n, "kv_pd")
    Jt = np.swapaxes(J, 1, 2)
    Kp_theta = Jt @ Kp @ J + Kpd  # Sec. VI-D
    Kv_theta = Jt @ Kv @ J + Kvd  # Sec. VI-D
    return Kp_theta, Kv_theta
