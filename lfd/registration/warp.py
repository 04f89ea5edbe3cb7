"""Warping force-augmented trajectories with a registration warp (paper 001, Sec. IV-B, V-A).

For a warp ``f`` (e.g. :attr:`TPSRPMResult.forward`) and a demonstration
trajectory with end-effector positions ``q_t`` (m), orientations ``R_t``
(rotation matrices, body -> world, or quaternions ``(x, y, z, w)`` as in
PyBullet and scipy), forces ``u_t`` (N) and torques ``tau_t`` (N m):

* positions: ``q~_t = f(q_t)``;
* orientations: ``R~_t = orth(J(q_t) R_t)`` where ``orth`` is the polar
  factor (nearest rotation, via SVD) -- Schulman et al.'s warp of the
  gripper frame;
* forces and torques: ``u~_t = J(q_t) u_t`` and ``tau~_t = J(q_t) tau_t``,
  with the Jacobian ``df/dp`` evaluated at the *demonstrated* position
  (eq. in Sec. V-A: ``u~_t = df/dp(q^_{p,t}) u^_t``); no normalisation, so a
  stretching warp scales the force too, as in Lee et al.'s code.

Any object with ``__call__(points) -> (n, 3)`` and ``jacobian(points) -> (n, 3, 3)``
(``J[m, g, a] = d f_g / d x_a``) works as the warp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["orthonormalize", "warp_poses", "warp_forces", "warp_trajectory", "WarpedTrajectory"]


def orthonormalize(mats, method: str = "polar") -> np.ndarray:
    """Project matrices onto the nearest rotations.

    Parameters
    ----------
    mats : ndarray, shape (..., 3, 3)
    method : {"polar", "cross"}
        ``"polar"``: ``U V^T`` of the SVD ``M = U S V^T`` (closest rotation in
        Frobenius norm; the sign of the last singular vector is flipped if
        needed so that ``det = +1``).  ``"cross"``: the Berkeley reference's
        ``orthogonalize3_cross`` (keep the z column's direction,
        ``y = normalize(z x x)``, ``x = y x z``).

    Returns
    -------
    ndarray, shape (..., 3, 3), proper rotations
    """
    M = np.asarray(mats, dtype=np.float64)
    if M.shape[-2:] != (3, 3):
        raise ValueError(f"mats must have shape (..., 3, 3), got {M.shape}")
    if method == "polar":
        U, _, Vt = np.linalg.svd(M)
        d = np.sign(np.linalg.det(U @ Vt))
        d = np.where(d == 0, 1.0, d)
        U = U.copy()
        U[..., :, 2] *= d[..., None]
        return U @ Vt
    if method == "cross":
        x = M[..., :, 0]
        z = M[..., :, 2]
        z = z / np.linalg.norm(z, axis=-1, keepdims=True)
        y = np.cross(z, x)
        y = y / np.linalg.norm(y, axis=-1, keepdims=True)
        x = np.cross(y, z)
        return np.stack([x, y, z], axis=-1)
    raise ValueError(f"method must be 'polar' or 'cross', got {method!r}")


def _positions(p, name="positions") -> np.ndarray:
    arr = np.asarray(p, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (T, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def _vectors(v, T, name) -> np.ndarray:
    arr = np.asarray(v, dtype=np.float64)
    if arr.shape != (T, 3):
        raise ValueError(f"{name} must have shape ({T}, 3) like positions, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


def _rotations(r, T):
    """Return (matrices (T,3,3), was_quaternion)."""
    arr = np.asarray(r, dtype=np.float64)
    if arr.shape == (T, 4):
        from scipy.spatial.transform import Rotation

        if not np.all(np.isfinite(arr)) or np.any(np.linalg.norm(arr, axis=1) < 1e-12):
            raise ValueError("rotations: quaternions must be finite and non-zero")
        return Rotation.from_quat(arr).as_matrix(), True
    if arr.shape != (T, 3, 3):
        raise ValueError(f"rotations must have shape ({T}, 3, 3) or ({T}, 4) (quaternions x, y, z, w), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("rotations contain NaN or infinite values")
    return arr, False


def _to_quat(R):
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_quat()


def warp_poses(tps, positions, rotations, method: str = "polar", jacobian=None):
    """Warp end-effector poses.

    Parameters
    ----------
    tps : TPS or warp-like
        Warp with ``__call__`` and ``jacobian``.
    positions : ndarray, shape (T, 3)
        Demonstrated positions (m).
    rotations : ndarray, shape (T, 3, 3) or (T, 4)
        Orientations as rotation matrices (body -> world) or quaternions
        ``(x, y, z, w)``; the output uses the same representation.
    method : {"polar", "cross"}
        Re-orthonormalisation of ``J R`` (see :func:`orthonormalize`).
    jacobian : ndarray, shape (T, 3, 3), optional
        Precomputed ``tps.jacobian(positions)``.

    Returns
    -------
    positions : ndarray, shape (T, 3)
        ``f(q_t)`` (m).
    rotations : ndarray, shape (T, 3, 3) or (T, 4)
        ``orth(J(q_t) R_t)``.
    """
    q = _positions(positions)
    R, was_quat = _rotations(rotations, q.shape[0])
    J = tps.jacobian(q) if jacobian is None else np.asarray(jacobian, dtype=np.float64)
    Rw = orthonormalize(J @ R, method=method)
    return np.asarray(tps(q)), (_to_quat(Rw) if was_quat else Rw)


def warp_forces(tps, positions, forces, torques=None, jacobian=None):
    """Warp forces (and torques) by the warp's Jacobian at the demo positions (Sec. V-A).

    Parameters
    ----------
    tps : TPS or warp-like
    positions : ndarray, shape (T, 3)
        Demonstrated (unwarped) end-effector positions ``q^_{p,t}`` (m).
    forces : ndarray, shape (T, 3)
        Demonstrated forces ``u^_t`` (N).
    torques : ndarray, shape (T, 3), optional
        Demonstrated torques (N m), mapped with the same Jacobian.
    jacobian : ndarray, shape (T, 3, 3), optional
        Precomputed ``tps.jacobian(positions)``.

    Returns
    -------
    forces : ndarray, shape (T, 3)
        ``J(q^_t) u^_t`` (N); if ``torques`` is given, the tuple
        ``(forces, torques)``.
    """
    q = _positions(positions)
    T = q.shape[0]
    F = _vectors(forces, T, "forces")
    J = tps.jacobian(q) if jacobian is None else np.asarray(jacobian, dtype=np.float64)
    Fw = np.einsum("tga,ta->tg", J, F)
    if torques is None:
        return Fw
    tau = _vectors(torques, T, "torques")
    return Fw, np.einsum("tga,ta->tg", J, tau)


@dataclass
class WarpedTrajectory:
    """Output of :func:`warp_trajectory` (``None`` for channels not given).

    Attributes
    ----------
    positions : ndarray, shape (T, 3)  (m)
    rotations : ndarray, shape (T, 3, 3) or (T, 4), or None
    forces : ndarray, shape (T, 3), or None  (N)
    torques : ndarray, shape (T, 3), or None  (N m)
    jacobians : ndarray, shape (T, 3, 3)
        Warp Jacobian at the demonstrated positions.
    """

    positions: np.ndarray
    rotations: np.ndarray | None
    forces: np.ndarray | None
    torques: np.ndarray | None
    jacobians: np.ndarray


def warp_trajectory(
    tps, positions, rotations=None, forces=None, torques=None, method: str = "polar"
) -> WarpedTrajectory:
    """Warp a force-augmented trajectory into the test scene (paper 001, Sec. V-B).

    ``q~_t = f(q_t)``, ``R~_t = orth(J R_t)``, ``u~_t = J u_t``,
    ``tau~_t = J tau_t`` with ``J = df/dp(q_t)`` computed once.

    Parameters
    ----------
    tps : TPS or warp-like
    positions : ndarray, shape (T, 3)
        End-effector positions (m).
    rotations : ndarray, shape (T, 3, 3) or (T, 4), optional
    forces : ndarray, shape (T, 3), optional  (N)
    torques : ndarray, shape (T, 3), optional  (N m)
    method : {"polar", "cross"}

    Returns
    -------
    WarpedTrajectory
    """
    q = _positions(positions)
    J = tps.jacobian(q)
    if not np.all(np.isfinite(J)):
        raise ValueError("the warp's Jacobian is not finite at the given positions")
    pos = np.asarray(tps(q))
    rot = None
    if rotations is not None:
        _, rot = warp_poses(tps, q, rotations, method=method, jacobian=J)
    F = tau = None
    if forces is not None:
        if torques is not None:
            F, tau = warp_forces(tps, q, forces, torques, jacobian=J)
        else:
            F = warp_forces(tps, q, forces, jacobian=J)
    elif torques is not None:
        tau = warp_forces(tps, q, torques, jacobian=J)
    return WarpedTrajectory(pos, rot, F, tau, J)
