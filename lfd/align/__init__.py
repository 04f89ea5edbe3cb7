"""Dynamic time warping (multidimensional) and resampling of demonstrations.

* :func:`dtw_path` -- optimal DTW path and cost between two sequences
  (squared-Euclidean local cost, optional Sakoe-Chiba band), numba kernel.
* :func:`align_demos` -- warp several demonstrations onto a reference
  demonstration's time axis; returns :class:`AlignedDemos`.
* :func:`resample` -- linear resampling along the time axis.
"""

from .demos import AlignedDemos, align_demos, resample
from .dtw import dtw_path, znormalize_sequence

__all__ = ["dtw_path", "znormalize_sequence", "align_demos", "AlignedDemos", "resample"]
