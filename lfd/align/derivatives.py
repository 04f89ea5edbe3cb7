"""Velocity and acceleration of sampled positions, as the sculpting device's encoders give them.

The device (paper 000, Sec. IV-A) records positions; velocity and acceleration are central
differences of them, each low-passed by a zero-phase filter. The teacher's recorded demos
(:func:`lfd.sim.sculpt.teacher.sense`) and the executions of a learned policy
(:mod:`lfd.experiments.sculpt_generalize`) use the same estimate.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, filtfilt

__all__ = ["estimate_derivatives"]


def estimate_derivatives(x: np.ndarray, dt: float, cutoff_Hz: float):
    """Velocity and acceleration from sampled positions.

    Central differences, each followed by a zero-phase 2nd-order Butterworth
    low-pass at ``cutoff_Hz``.

    Parameters
    ----------
    x : ndarray, shape (N, ...)
        Positions (m) sampled every ``dt`` s.

    Returns
    -------
    xd, xdd : ndarray, shape (N, ...)
    """
    nyq = 0.5 / dt
    wn = min(cutoff_Hz / nyq, 0.99)
    b, a = butter(2, wn)
    padlen = min(3 * max(len(a), len(b)), x.shape[0] - 1)
    xd = filtfilt(b, a, np.gradient(x, dt, axis=0), axis=0, padlen=padlen)
    xdd = filtfilt(b, a, np.gradient(xd, dt, axis=0), axis=0, padlen=padlen)
    return xd, xdd
