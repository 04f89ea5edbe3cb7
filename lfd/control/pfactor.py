"""The stiffness fraction ``pfactor`` of the authors' execution code (paper 001). numpy only.

The paper's text executes the learned gains as they are (Sec. VI-C, eq. (2)). The authors'
public execution code (Berkeley ``rll/lfd``, ``lfd/environment/robot_world.py``, the
force-execution branch) instead adds the robot's default PD gains scaled by a factor read from
the learned stiffness: it stores the per-DOF position gains with a negative sign, clips them to
``<= 0`` and takes ``np.max(np.diag(Kp)[0:3]) / -100``. The largest of three non-positive
numbers is the one closest to zero, so that factor is the *smallest* translational stiffness
magnitude over 100 N/m: an arm is stiff only when it is stiff along every axis.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["pfactor"]


def pfactor(Kp, ref_N_m: float) -> np.ndarray:
    """``clip(min_{x,y,z} |Kp_ii| / ref_N_m, 0, 1)`` per arm and time step.

    Parameters
    ----------
    Kp : array_like, shape (..., 3, 3)
        Translational stiffness (N/m) of each arm and time step, diagonal or full; only its
        diagonal entries are read, by magnitude (the authors store them negative, this
        package positive).
    ref_N_m : float
        The stiffness (N/m) that gives the full factor 1. The authors' code divides by 100 N/m,
        the paper's prior stiffness K0p for its PR2 (Sec. VII).

    Returns
    -------
    ndarray, shape (...)
        The factor in [0, 1]: 0 where some axis has no stiffness, 1 where every axis reaches
        ``ref_N_m``.

    Raises
    ------
    ValueError
        ``Kp`` is not of shape (..., 3, 3), holds NaN or infinite values, or ``ref_N_m`` is not a
        finite number > 0.
    """
    K = np.asarray(Kp, dtype=float)
    if K.ndim < 2 or K.shape[-2:] != (3, 3):
        raise ValueError(
            f"pfactor: Kp must have shape (..., 3, 3) (a 3x3 translational stiffness per arm and "
            f"time step), got shape {K.shape}"
        )
    if not np.all(np.isfinite(K)):
        raise ValueError("pfactor: Kp contains NaN or infinite values; check the fitted gains")
    if (
        isinstance(ref_N_m, bool)
        or not isinstance(ref_N_m, (int, float, np.integer, np.floating))
        or not math.isfinite(float(ref_N_m))
        or float(ref_N_m) <= 0
    ):
        raise ValueError(
            f"pfactor: ref_N_m must be a finite stiffness > 0 in N/m (the authors use 100), got {ref_N_m!r}"
        )
    diag = np.abs(np.diagonal(K, axis1=-2, axis2=-1))  # (..., 3)
    return np.clip(diag.min(axis=-1) / float(ref_N_m), 0.0, 1.0)
