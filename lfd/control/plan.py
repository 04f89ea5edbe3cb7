"""The task-space command a world executes (paper 001, Sec. VI): a plain-array dataclass.

A :class:`ControllerPlan` is what both a scripted teacher and a learned policy hand to a world
(:func:`lfd.sim.world.execute_plan`): per-time-step end-effector targets, feed-forward forces,
stiffness and damping matrices and gripper open/close commands for every arm. numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .gains import as_gain_matrix

__all__ = ["ControllerPlan"]


@dataclass
class ControllerPlan:
    """Time-indexed task-space command for ``n_arms`` end effectors.

    Parameters
    ----------
    t_s : ndarray, shape (T,)
        Plan times in s (strictly increasing, starting at 0).
    pos_m : ndarray, shape (T, n_arms, 3)
        Desired end-effector positions.
    vel_m_s : ndarray, shape (T, n_arms, 3)
        Desired end-effector velocities.
    force_N : ndarray, shape (T, n_arms, 3)
        Feed-forward forces ``u`` (applied by Jacobian transpose on an arm).
    Kp : ndarray, shape (T, n_arms, 3, 3)
        Position gains in N/m.
    Kv : ndarray, shape (T, n_arms, 3, 3)
        Velocity gains in N s/m.
    grip : ndarray, shape (T, n_arms), int
        1 = gripper closed (grasp the nearest graspable point on the rising
        edge), 0 = open (release on the falling edge).
    stage : ndarray, shape (T,), int
        Stage index, copied into the recording.
    quat_xyzw : ndarray, shape (T, n_arms, 4), optional
        Desired orientations; ``None`` keeps the initial ones.
    """

    t_s: np.ndarray
    pos_m: np.ndarray
    vel_m_s: np.ndarray
    force_N: np.ndarray
    Kp: np.ndarray
    Kv: np.ndarray
    grip: np.ndarray
    stage: np.ndarray
    quat_xyzw: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        self.t_s = np.asarray(self.t_s, float)
        T = self.t_s.shape[0]
        self.pos_m = np.asarray(self.pos_m, float)
        n = self.pos_m.shape[1]
        self.vel_m_s = np.asarray(self.vel_m_s, float)
        self.force_N = np.asarray(self.force_N, float)
        self.Kp = as_gain_matrix(self.Kp, n, 3, T) if np.ndim(self.Kp) < 4 else np.asarray(self.Kp, float)
        self.Kv = as_gain_matrix(self.Kv, n, 3, T) if np.ndim(self.Kv) < 4 else np.asarray(self.Kv, float)
        self.grip = np.asarray(self.grip, int)
        self.stage = np.asarray(self.stage, int)
        for name, shape in [
            ("pos_m", (T, n, 3)),
            ("vel_m_s", (T, n, 3)),
            ("force_N", (T, n, 3)),
            ("Kp", (T, n, 3, 3)),
            ("Kv", (T, n, 3, 3)),
            ("grip", (T, n)),
            ("stage", (T,)),
        ]:
            a = getattr(self, name)
            if a.shape != shape:
                raise ValueError(f"ControllerPlan.{name} has shape {a.shape}, expected {shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"ControllerPlan.{name} contains NaN/inf")
        if self.quat_xyzw is not None:
            self.quat_xyzw = np.asarray(self.quat_xyzw, float).reshape(T, n, 4)
        if T < 2 or np.any(np.diff(self.t_s) <= 0):
            raise ValueError("ControllerPlan.t_s must be strictly increasing with >= 2 samples")

    @property
    def n_arms(self) -> int:
        return self.pos_m.shape[1]

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def sample(self, t: np.ndarray) -> "ControllerPlan":
        """Resample at times ``t`` (linear for continuous fields, hold for grip/stage)."""
        t = np.asarray(t, float)
        idx = np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, self.t_s.size - 1)

        def lin(a):
            flat = a.reshape(a.shape[0], -1)
            out = np.empty((t.size, flat.shape[1]))
            for j in range(flat.shape[1]):
                out[:, j] = np.interp(t, self.t_s, flat[:, j])
            return out.reshape((t.size,) + a.shape[1:])

        q = None
        if self.quat_xyzw is not None:
            q = lin(self.quat_xyzw)
            q /= np.linalg.norm(q, axis=-1, keepdims=True)
        return ControllerPlan(
            t,
            lin(self.pos_m),
            lin(self.vel_m_s),
            lin(self.force_N),
            lin(self.Kp),
            lin(self.Kv),
            self.grip[idx],
            self.stage[idx],
            q,
            dict(self.meta),
        )

    @classmethod
    def from_dict(cls, d: dict) -> "ControllerPlan":
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown ControllerPlan field(s) {unknown}; known: {sorted(names)}")
        return cls(**d)
