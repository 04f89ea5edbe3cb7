"""Multidimensional (dependent) dynamic time warping with an optimal path.

The dynamic programme runs in a numba kernel that keeps two rows of the
cumulative cost and a compact ``int8`` matrix of back-pointers (one byte per
cell of the band), so memory is ``O(N * band)`` bytes rather than the
``O(N * M)`` float64 matrix of a full warping-paths table.

Definitions
-----------
For ``a`` of shape ``(N, D)`` and ``b`` of shape ``(M, D)`` the local cost of
the cell ``(i, j)`` is the squared Euclidean distance between frames,
``c(i, j) = sum_k (a[i, k] - b[j, k])**2`` (dependent DTW, "DTW_D", as in
dtaidistance and tslearn). The cumulative cost obeys

    C(i, j) = c(i, j) + min(C(i-1, j-1), C(i-1, j), C(i, j-1)),  C(0, 0) = c(0, 0),

and the DTW cost is ``C(N-1, M-1)``: the sum of the local costs along the
optimal path. dtaidistance's ``dtw_ndim.distance`` reports the square root of
this number; tslearn's ``dtw`` also reports the square root.
"""

from __future__ import annotations

import numbers

import numpy as np
from numba import njit

__all__ = ["dtw_path", "check_sequence", "znormalize_sequence"]


# --------------------------------------------------------------------------- kernel
@njit(cache=True, nogil=True)
def _dtw_kernel(a, bT, w):  # pragma: no cover - compiled
    """DTW dynamic programme on the band ``|i - j| <= w``.

    a : (N, D) float64 C-contiguous; bT : (D, M) float64 C-contiguous
    (``b`` transposed, so that the local-cost row is computed with unit
    stride); w : band half-width, ``>= |N - M|`` (``w >= max(N, M)`` means no
    band).

    Returns (path (L, 2) int64, cost float64).
    Back-pointers: 0 = diagonal (i-1, j-1), 1 = up (i-1, j), 2 = left (i, j-1);
    ties are broken in that order.
    """
    N = a.shape[0]
    D = a.shape[1]
    M = bT.shape[1]
    inf = np.inf

    lo = np.empty(N, np.int64)
    off = np.empty(N + 1, np.int64)
    off[0] = 0
    for i in range(N):
        j0 = i - w
        if j0 < 0:
            j0 = 0
        h = i + w
        if h > M - 1:
            h = M - 1
        lo[i] = j0
        off[i + 1] = off[i] + (h - j0 + 1)
    dirs = np.empty(off[N], np.int8)

    # Cumulative-cost rows with a one-cell guard on the left: P[j + 1] holds
    # column j, P[0] is the (always infinite) column -1.
    P = np.full(M + 2, inf)
    C = np.full(M + 2, inf)
    row = np.empty(M)
    P[0] = 0.0  # virtual C(-1, -1) = 0 so that row 0 needs no special case
    for i in range(N):
        j0 = lo[i]
        width = off[i + 1] - off[i]
        h = j0 + width - 1
        # Loops run over 0..width-1 on views: indices the compiler knows are
        # non-negative need no wrap-around check, so the cost loop vectorises.
        rv = row[j0 : h + 1]
        for jj in range(width):
            rv[jj] = 0.0
        for k in range(D):
            aik = a[i, k]
            bv = bT[k, j0 : h + 1]
            for jj in range(width):
                d = aik - bv[jj]
                rv[jj] += d * d
        # recurrence; `left` carries C(i, j-1) in a register
        pv = P[j0 : h + 2]  # pv[jj] = C(i-1, j0+jj-1), pv[jj+1] = C(i-1, j0+jj)
        cv = C[j0 + 1 : h + 2]
        dv = dirs[off[i] : off[i + 1]]
        left = inf
        for jj in range(width):
            dg = pv[jj]
            up = pv[jj + 1]
            if dg <= up and dg <= left:
                m = dg
                dr = 0
            elif up <= left:
                m = up
                dr = 1
            else:
                m = left
                dr = 2
            left = m + rv[jj]
            cv[jj] = left
            dv[jj] = dr
        # cells just outside the band must read as infinite in the next row
        C[j0] = inf
        if h + 2 <= M:
            C[h + 2] = inf
        P[0] = inf  # drop the virtual start after row 0
        P, C = C, P
    cost = P[M]

    # backtrack from (N-1, M-1) to (0, 0)
    buf = np.empty((N + M - 1, 2), np.int64)
    i = N - 1
    j = M - 1
    n = 0
    while True:
        buf[n, 0] = i
        buf[n, 1] = j
        n += 1
        if i == 0 and j == 0:
            break
        dr = dirs[off[i] + j - lo[i]]
        if dr == 0:
            i -= 1
            j -= 1
        elif dr == 1:
            i -= 1
        else:
            j -= 1
    path = np.empty((n, 2), np.int64)
    for k in range(n):
        path[k, 0] = buf[n - 1 - k, 0]
        path[k, 1] = buf[n - 1 - k, 1]
    return path, cost


# ------------------------------------------------------------------- validation
def check_sequence(x, name: str = "a") -> np.ndarray:
    """Validate one sequence and return it as a C-contiguous float64 (n, D) array.

    Parameters
    ----------
    x : array_like, shape (n,) or (n, D)
        Time first; a 1-D array is one channel (``D = 1``).
    name : str
        Argument name used in error messages.

    Raises
    ------
    ValueError
        Non-numeric, not 1-D/2-D, empty (no samples or no channels), or
        containing NaN/inf.
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape (n_samples, n_dims); {exc}") from None
    if arr.ndim == 1:
        arr = arr[:, None]
    elif arr.ndim != 2:
        raise ValueError(
            f"{name} must have shape (n_samples,) or (n_samples, n_dims), got an array of shape {arr.shape}"
        )
    if arr.shape[0] == 0:
        raise ValueError(f"{name} is empty (0 samples); DTW needs at least one sample per sequence")
    if arr.shape[1] == 0:
        raise ValueError(f"{name} has 0 channels (shape {arr.shape}); DTW needs at least one")
    finite = np.isfinite(arr)
    if not finite.all():
        r, c = np.argwhere(~finite)[0]
        raise ValueError(
            f"{name} contains {int((~finite).sum())} non-finite value(s) (NaN/inf), first at "
            f"sample {int(r)}, channel {int(c)}; remove or interpolate them before aligning"
        )
    return np.ascontiguousarray(arr)


def znormalize_sequence(x: np.ndarray) -> np.ndarray:
    """Z-normalise each channel of one sequence over its own samples.

    Parameters
    ----------
    x : ndarray, shape (n, D)

    Returns
    -------
    ndarray, shape (n, D)
        ``(x - mean) / std`` per channel (population std). A constant channel
        (all samples equal, or zero std) becomes all zeros instead of NaN.
    """
    x = np.asarray(x, dtype=np.float64)
    mu = x.mean(axis=0)
    sd = x.std(axis=0)
    const = (np.ptp(x, axis=0) == 0) | ~(sd > 0)
    scale = np.where(const, 1.0, sd)
    out = (x - mu) / scale
    if const.any():
        out[:, const] = 0.0
    return out


def _check_window(window, n: int, m: int) -> int:
    """Return the effective band half-width (``max(n, m)`` when unbanded)."""
    if window is None:
        return max(n, m)
    if isinstance(window, (bool, np.bool_)) or not isinstance(window, numbers.Integral):
        if isinstance(window, numbers.Real) and float(window).is_integer() and not isinstance(window, (bool, np.bool_)):
            window = int(window)
        else:
            raise ValueError(f"window must be None or a non-negative integer number of samples, got {window!r}")
    window = int(window)
    if window < 0:
        raise ValueError(f"window must be None or a non-negative integer number of samples, got {window}")
    return min(max(window, abs(n - m)), max(n, m))


# ------------------------------------------------------------------------ API
def dtw_path(a, b, window=None, znormalize=False):
    """Optimal multidimensional DTW alignment of two sequences.

    Parameters
    ----------
    a : array_like, shape (N, D) or (N,)
        First sequence, time along axis 0 (a 1-D array is one channel).
    b : array_like, shape (M, D) or (M,)
        Second sequence, same number of channels ``D`` as ``a``.
    window : int or None, default None
        Sakoe-Chiba band half-width in samples: only cells with
        ``|i - j| <= window`` are allowed. If ``|N - M|`` exceeds ``window``
        the band is widened to ``|N - M|`` (otherwise the end cell
        ``(N-1, M-1)`` would be unreachable). ``None`` means no band.
        ``window=w`` matches dtaidistance's ``window=w + 1`` for equal lengths.
    znormalize : bool, default False
        Z-normalise each channel of each sequence separately (per sequence,
        per channel, population std) before aligning; a constant channel
        becomes zero rather than NaN. The returned ``cost`` is then in
        normalised units.

    Returns
    -------
    path : ndarray of int64, shape (L, 2)
        Pairs ``(i, j)`` from ``(0, 0)`` to ``(N-1, M-1)``, every step in
        ``{(1, 0), (0, 1), (1, 1)}``; ``max(N, M) <= L <= N + M - 1``.
    cost : float
        Sum of the local costs ``||a[i] - b[j]||**2`` along ``path``, which is
        the minimum over all admissible warping paths (units of ``a`` squared).
        dtaidistance's ``dtw_ndim.distance`` returns ``sqrt(cost)``.

    Notes
    -----
    The path is optimal. When several optimal paths exist, the one returned is
    fixed by the back-pointer rule: at every cell the predecessor with the
    smallest cumulative cost is taken, preferring on ties the diagonal
    ``(i-1, j-1)``, then ``(i-1, j)``, then ``(i, j-1)``.

    Time is ``O(N * band * D)``; memory is one byte per band cell plus two
    float64 rows. The first call compiles the numba kernel (cached on disk).

    Raises
    ------
    ValueError
        Empty sequences, NaN/inf values, different channel counts, a negative
        or non-integer ``window``, or a cost that overflows float64.

    Examples
    --------
    >>> path, cost = dtw_path([0., 1., 2.], [0., 0., 1., 2.])
    >>> path.tolist(), cost
    ([[0, 0], [0, 1], [1, 2], [2, 3]], 0.0)
    """
    a = check_sequence(a, "a")
    b = check_sequence(b, "b")
    if a.shape[1] != b.shape[1]:
        raise ValueError(
            f"a and b must have the same number of channels (last axis); got a with "
            f"{a.shape[1]} (shape {a.shape}) and b with {b.shape[1]} (shape {b.shape})"
        )
    w = _check_window(window, a.shape[0], b.shape[0])
    if znormalize:
        a = np.ascontiguousarray(znormalize_sequence(a))
        b = np.ascontiguousarray(znormalize_sequence(b))
    path, cost = _dtw_kernel(a, np.ascontiguousarray(b.T), w)
    cost = float(cost)
    if not np.isfinite(cost):
        raise ValueError(
            "the DTW cost overflowed float64 (values too large to square); rescale a and b or use znormalize=True"
        )
    return path, cost
