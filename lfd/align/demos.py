"""Time-align several demonstrations to a reference one with DTW.

Each demonstration is aligned to the reference by :func:`lfd.align.dtw_path`
on a set of feature channels; every warped channel is then expressed on the
reference time axis, where the value at reference sample ``i`` is the mean
(or, with ``reduce="first"``, the first) of the demonstration's samples
matched to ``i``. Optionally everything is then
resampled to a fixed number of points by linear interpolation.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from .dtw import dtw_path

__all__ = ["AlignedDemos", "align_demos", "resample"]

TIME_CHANNEL = "t_s"


@dataclass
class AlignedDemos:
    """Demonstrations warped onto a common time axis.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Common time axis in s: the reference demo's sample times, or ``T``
        equally spaced times spanning them if ``n_samples`` was given.
    channels : dict of str to ndarray, shape (K, T, ...)
        Warped channels stacked over the ``K`` demonstrations (in input order).
    source_t : ndarray, shape (K, T)
        For each demo, its own time (s) mapped to each common sample: the mean
        (``reduce="first"``: the first) of the times of the samples matched to it. Row ``reference`` equals
        ``t``. It is the (monotone, non-decreasing) time-warping function.
    paths : list of ndarray of int64, shape (L_k, 2)
        DTW paths ``(i_reference, j_demo)`` in original sample indices (before
        any resampling); the reference's own path is the diagonal.
    costs : ndarray, shape (K,)
        DTW costs (sum of squared feature distances along the path, in
        z-normalised units when ``znormalize=True``); 0 for the reference.
    reference : int
        Index of the reference demonstration.
    features : list of str
        Channels that drove the alignment.
    """

    t: np.ndarray
    channels: dict[str, np.ndarray]
    source_t: np.ndarray
    paths: list[np.ndarray]
    costs: np.ndarray
    reference: int
    features: list[str] = field(default_factory=list)

    @property
    def n_demos(self) -> int:
        """Number of demonstrations ``K``."""
        return int(self.source_t.shape[0])

    @property
    def n_samples(self) -> int:
        """Number of common time samples ``T``."""
        return int(self.t.shape[0])

    def as_demos(self) -> list[dict[str, np.ndarray]]:
        """Return one dict per demo: ``t_s`` (the common axis ``t``) plus its channels, each (T, ...)."""
        out = []
        for k in range(self.n_demos):
            d = {TIME_CHANNEL: self.t.copy()}
            for name, arr in self.channels.items():
                d[name] = arr[k].copy()
            out.append(d)
        return out


# ----------------------------------------------------------------- resampling
def resample(t, values, n_samples, axis=0):
    """Resample ``values`` at ``n_samples`` equally spaced times by linear interpolation.

    Parameters
    ----------
    t : array_like, shape (T,)
        Strictly increasing sample times (s).
    values : array_like, shape (..., T, ...)
        Samples; axis ``axis`` is time, any trailing (and leading) shape.
    n_samples : int
        Number of output samples, ``>= 2``; the output spans ``[t[0], t[-1]]``.
    axis : int, default 0
        Time axis of ``values``.

    Returns
    -------
    t_new : ndarray, shape (n_samples,)
        ``np.linspace(t[0], t[-1], n_samples)``.
    values_new : ndarray, shape of ``values`` with ``n_samples`` along ``axis``
        Float64 linear interpolation; the end points are reproduced exactly.

    Raises
    ------
    ValueError
        ``t`` not 1-D, shorter than 2, not finite or not strictly increasing;
        ``values`` with a different number of samples along ``axis``;
        ``n_samples`` not an integer ``>= 2``.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or t.shape[0] < 2:
        raise ValueError(f"t must be a 1-D array of at least 2 sample times, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t contains NaN/inf")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(f"t must be strictly increasing; t[{k + 1}] = {t[k + 1]} <= t[{k}] = {t[k]}")
    n_samples = _check_n_samples(n_samples)
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 0:
        raise ValueError("values must have a time axis; got a scalar")
    try:
        values = np.moveaxis(values, axis, 0)
    except np.exceptions.AxisError:
        raise ValueError(f"axis={axis} is out of range for values of shape {values.shape}") from None
    if values.shape[0] != t.shape[0]:
        raise ValueError(f"values has {values.shape[0]} samples along axis {axis} but t has {t.shape[0]}")
    t_new = np.linspace(t[0], t[-1], n_samples)
    t_new[-1] = t[-1]
    idx = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, t.shape[0] - 2)
    w = (t_new - t[idx]) / (t[idx + 1] - t[idx])
    w = w.reshape((-1,) + (1,) * (values.ndim - 1))
    out = values[idx] * (1.0 - w) + values[idx + 1] * w
    return t_new, np.moveaxis(out, 0, axis)


def _check_n_samples(n_samples) -> int:
    if isinstance(n_samples, (bool, np.bool_)) or not isinstance(n_samples, numbers.Integral):
        raise ValueError(f"n_samples must be an integer >= 2 (or None), got {n_samples!r}")
    if n_samples < 2:
        raise ValueError(f"n_samples must be an integer >= 2 (or None), got {n_samples}")
    return int(n_samples)


# ----------------------------------------------------------------- alignment
def _as_channels(demo: Any, k: int) -> tuple[dict[str, np.ndarray], str, set[str]]:
    """Return (channels, time channel name, static channel names) of one demo."""
    if hasattr(demo, "channels") and hasattr(demo, "kind"):  # lfd.data.Demo
        chans = demo.channels
        time_name, static = TIME_CHANNEL, set()
        try:
            schema = demo.schema
            time_name, static = schema.time_channel, set(schema.static_names)
        except (KeyError, ValueError):
            pass
    elif isinstance(demo, Mapping):
        chans, time_name, static = demo, TIME_CHANNEL, set()
    else:
        raise ValueError(
            f"demos[{k}] is a {type(demo).__name__}; expected an lfd.data.Demo or a dict "
            "mapping channel names to arrays"
        )
    chans = {str(n): np.asarray(v) for n, v in chans.items()}
    return chans, time_name, static


def _time_axis(chans, time_name, k) -> np.ndarray:
    if time_name not in chans:
        raise ValueError(f"demos[{k}] has no time channel {time_name!r} (time in s); it has {sorted(chans)}")
    t = np.asarray(chans[time_name], dtype=np.float64)
    if t.ndim != 1 or t.shape[0] < 1:
        raise ValueError(f"demos[{k}]: time channel {time_name!r} must be 1-D and non-empty, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"demos[{k}]: time channel {time_name!r} contains NaN/inf")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"demos[{k}]: time channel {time_name!r} is not strictly increasing")
    return t


def _is_float(arr: np.ndarray) -> bool:
    return np.issubdtype(arr.dtype, np.floating)


def _check_names(names, what, available, k) -> list[str]:
    if isinstance(names, str):
        names = [names]
    names = list(names)
    if not names:
        raise ValueError(f"{what} is empty; name at least one channel (available: {sorted(available)})")
    missing = [n for n in names if n not in available]
    if missing:
        raise ValueError(
            f"unknown channel name(s) {missing} in {what}: demos[{k}] has time-indexed channels {sorted(available)}"
        )
    return names


def align_demos(
    demos: Sequence[Any],
    reference: int = 0,
    features: Sequence[str] | None = None,
    channels: Sequence[str] | None = None,
    window: int | None = None,
    znormalize: bool | str = True,
    n_samples: int | None = None,
    reduce: str = "mean",
) -> AlignedDemos:
    """DTW-align demonstrations to a reference demonstration.

    Parameters
    ----------
    demos : sequence of lfd.data.Demo or of dict str -> ndarray
        ``K >= 1`` demonstrations. Channels are arrays whose first axis is time
        (same length within a demo); a ``t_s`` channel (or the Demo schema's
        time channel) holds strictly increasing sample times in s. Demos may
        have different lengths.
    reference : int, default 0
        Index of the reference demo whose time axis is kept (negative indices
        count from the end).
    features : sequence of str, optional
        Channels that drive the alignment; their trailing dimensions are
        flattened and concatenated into one feature vector per sample.
        Default: every floating-point time-indexed channel except the time
        channel that all demos share.
    channels : sequence of str, optional
        Channels to warp. Default: every time-indexed channel except the time
        channel that all demos share (the time axis is returned as ``t`` and
        the time-warping function as ``source_t``).
    window : int, optional
        Sakoe-Chiba band half-width in samples, see :func:`dtw_path`.
    znormalize : bool or {"pooled", "per_demo"}, default True
        Scale the feature columns before aligning, so that channels in
        different units (m, N) weigh equally. ``True`` or ``"pooled"``:
        z-normalise each feature column with its mean and std pooled over
        the samples of all demos, i.e. the same affine map for every demo
        (constant columns become 0). ``"per_demo"``: z-normalise each demo's
        columns with its own statistics, as ``dtw_path(..., znormalize=True)``
        does. ``False``: raw values.
    n_samples : int, optional
        If given, resample the warped channels to this many equally spaced
        times on the reference time span by linear interpolation.
    reduce : {"mean", "first"}, default "mean"
        How the demo samples matched to one reference sample are combined:
        their mean, or the first of them (a single time index per reference
        step, ``q_t = q_{tau_t}``, as in Lee et al., Sec. V).

    Returns
    -------
    AlignedDemos

    Notes
    -----
    Demo ``k`` is aligned by ``dtw_path(reference_features, demo_features)``.
    The pooled normalisation is the default because per-demo statistics
    depend on how long each demo dwells in each part of the motion: a demo
    that is slow at the start has a different mean and std than a uniformly
    paced copy of the same motion, and per-demo normalisation then distorts
    it before alignment.
    The warped value at reference sample ``i`` is the mean of the demo's
    samples ``j`` matched to ``i`` on the path (every ``i`` is matched at
    least once). This keeps the reference time axis, so all warped demos have
    the reference's length (paper 001, Sec. V: time-align to demonstration
    D1; paper 000, Sec. IV-C: multidimensional DTW before learning).
    Integer/boolean channels (e.g. a phase label)
    take the first matched sample instead of the mean, and are resampled by
    the previous sample instead of linearly.

    Raises
    ------
    ValueError
        No demos; ``reference`` out of range; unknown channel names (the
        message lists the available ones); NaN/inf in a feature or warped
        channel; channels whose trailing shapes differ between demos; a time
        channel that is missing or not strictly increasing.
    """
    demos = _check_demos(demos)
    ref = _reference_index(reference, len(demos))
    if n_samples is not None:
        n_samples = _check_n_samples(n_samples)
    if reduce not in ("mean", "first"):
        raise ValueError(f"reduce must be 'mean' or 'first', got {reduce!r}")
    times, timed, time_names = _timed_channels(demos)
    features, channels = _select_channels(timed, ref, features, channels, time_names)
    _check_channel_values(timed, dict.fromkeys([*features, *channels]))
    all_feats, per_demo = _alignment_features(timed, times, features, znormalize)
    paths, costs = _dtw_to_reference(all_feats, ref, window, per_demo)
    out, source_t = _warp_to_reference(timed, times, paths, channels, ref, reduce)
    t = times[ref].copy()
    if n_samples is not None:
        t, out, source_t = _resample_aligned(t, out, source_t, n_samples)
    return AlignedDemos(
        t=t, channels=out, source_t=source_t, paths=paths, costs=costs, reference=ref, features=list(features)
    )


# ------------------------------------------------------- align_demos steps
def _check_demos(demos) -> list:
    """The demonstrations as a list.

    Parameters
    ----------
    demos : sequence
        The ``demos`` argument of :func:`align_demos`.

    Returns
    -------
    list
        ``list(demos)``, of length ``K >= 1``.

    Raises
    ------
    ValueError
        ``demos`` is a single demonstration (a mapping, a string or a ``Demo``) or empty.
    """
    if isinstance(demos, (Mapping, str)) or hasattr(demos, "channels"):
        raise ValueError("demos must be a sequence of demonstrations, not a single demonstration")
    demos = list(demos)
    if len(demos) < 1:
        raise ValueError("demos is empty; align_demos needs at least one demonstration")
    return demos


def _reference_index(reference, K: int) -> int:
    """Index of the reference demonstration.

    Parameters
    ----------
    reference : int
        Index into the ``K`` demonstrations; negative values count from the end.
    K : int
        Number of demonstrations (>= 1).

    Returns
    -------
    int
        ``reference % K``, in ``0..K-1``.

    Raises
    ------
    ValueError
        ``reference`` not an integer (booleans included) or outside ``-K..K-1``.
    """
    if isinstance(reference, (bool, np.bool_)) or not isinstance(reference, numbers.Integral):
        raise ValueError(f"reference must be an integer index into demos, got {reference!r}")
    if not -K <= reference < K:
        raise ValueError(f"reference={reference} is out of range for {K} demonstration(s) (valid: 0..{K - 1})")
    return int(reference) % K


def _timed_channels(demos: list) -> tuple[list[np.ndarray], list[dict[str, np.ndarray]], set[str]]:
    """Time axis and time-indexed channels of every demonstration.

    Parameters
    ----------
    demos : list of lfd.data.Demo or of dict str -> array_like
        ``K`` demonstrations.

    Returns
    -------
    times : list of ndarray, shape (T_k,)
        Each demo's strictly increasing sample times (s), float64.
    timed : list of dict of str to ndarray, shape (T_k, ...)
        Each demo's channels whose first axis is its time axis, without the time channel and the
        schema's static channels.
    time_names : set of str
        Names of the time channels (``t_s`` or the Demo schema's).

    Raises
    ------
    ValueError
        A demo that is neither a Demo nor a mapping, or whose time channel is missing or not
        strictly increasing.
    """
    parsed = [_as_channels(d, k) for k, d in enumerate(demos)]
    times = []
    timed = []
    time_names = set()
    for k, (chans, time_name, static) in enumerate(parsed):
        t = _time_axis(chans, time_name, k)
        times.append(t)
        time_names.add(time_name)
        n = t.shape[0]
        timed.append(
            {
                name: arr
                for name, arr in chans.items()
                if name != time_name and name not in static and arr.ndim >= 1 and arr.shape[0] == n
            }
        )
    return times, timed, time_names


def _select_channels(timed, ref: int, features, channels, time_names) -> tuple[list[str], list[str]]:
    """Feature channels (drive the alignment) and warped channels.

    Parameters
    ----------
    timed : list of dict of str to ndarray
        Time-indexed channels per demo (:func:`_timed_channels`).
    ref : int
        Index of the reference demo (its channel order is kept).
    features, channels : str or sequence of str or None
        The arguments of :func:`align_demos`; ``None`` selects the defaults there.
    time_names : set of str
        Time channel names, which ``channels`` may not name.

    Returns
    -------
    features : list of str
        Default: the floating-point channels every demo has, in the reference's order.
    channels : list of str
        Default: every channel every demo has, in the reference's order.

    Raises
    ------
    ValueError
        No default feature channel; an empty or unknown name; a time channel in ``channels``.
    """
    common = [n for n in timed[ref] if all(n in tc for tc in timed)]
    if features is None:
        features = [n for n in common if all(_is_float(tc[n]) for tc in timed)]
        if not features:
            raise ValueError(
                "no floating-point channel is shared by all demos to drive the alignment; "
                f"pass features= (demos[{ref}] has {sorted(timed[ref])})"
            )
    else:
        for k, tc in enumerate(timed):
            features = _check_names(features, "features", tc, k)
    if channels is None:
        channels = common
    else:
        for name in [channels] if isinstance(channels, str) else channels:
            if name in time_names:
                raise ValueError(
                    f"channels contains the time channel {name!r}; it is returned as "
                    "AlignedDemos.t (common axis) and AlignedDemos.source_t (per-demo warped times)"
                )
        for k, tc in enumerate(timed):
            channels = _check_names(channels, "channels", tc, k)
    return features, channels


def _check_channel_values(timed, names) -> None:
    """Check that the named channels can be stacked over the demos and hold finite real numbers.

    Parameters
    ----------
    timed : list of dict of str to ndarray
        Time-indexed channels per demo (:func:`_timed_channels`).
    names : iterable of str
        Channels to check (each once), all present in every demo.

    Raises
    ------
    ValueError
        Trailing shapes that differ between demos; a complex or non-numeric dtype (booleans are
        allowed); NaN/inf in a floating-point channel.
    """
    for name in names:
        shapes = {tc[name].shape[1:] for tc in timed}
        if len(shapes) > 1:
            raise ValueError(
                f"channel {name!r} has different trailing shapes across demos: "
                + ", ".join(f"demos[{k}] {tc[name].shape}" for k, tc in enumerate(timed))
            )
        for k, tc in enumerate(timed):
            arr = tc[name]
            if np.iscomplexobj(arr) or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_):
                raise ValueError(f"demos[{k}]: channel {name!r} is not real numeric (dtype {arr.dtype})")
            if _is_float(arr):
                bad = ~np.isfinite(arr)
                if bad.any():
                    idx = tuple(int(i) for i in np.argwhere(bad)[0])
                    raise ValueError(
                        f"demos[{k}]: channel {name!r} contains {int(bad.sum())} NaN/inf value(s), "
                        f"first at index {idx}; repair the demonstration before aligning"
                    )


def _alignment_features(timed, times, features, znormalize) -> tuple[list[np.ndarray], bool]:
    """Feature matrices of every demo, z-normalised as ``znormalize`` asks.

    Parameters
    ----------
    timed : list of dict of str to ndarray
        Time-indexed channels per demo (:func:`_timed_channels`).
    times : list of ndarray, shape (T_k,)
        Sample times per demo (s).
    features : list of str
        Feature channels; their trailing dimensions are flattened and concatenated.
    znormalize : bool or {"pooled", "per_demo"} or None
        ``True``/``"pooled"``: one affine map for all demos from the pooled mean and std per
        column (constant columns become 0); ``"per_demo"``: left to :func:`dtw_path`;
        ``False``/``None``: raw values.

    Returns
    -------
    feats : list of ndarray, shape (T_k, D)
        Float64 features per demo (in their channels' units unless pooled-normalised).
    per_demo : bool
        Whether :func:`dtw_path` is to z-normalise each demo itself.

    Raises
    ------
    ValueError
        An unknown ``znormalize``.
    """
    if znormalize is True:
        znormalize = "pooled"
    if znormalize not in (False, None, "pooled", "per_demo"):
        raise ValueError(f"znormalize must be True, False, 'pooled' or 'per_demo', got {znormalize!r}")
    all_feats = [
        np.concatenate([tc[f].reshape(t.shape[0], -1).astype(np.float64) for f in features], axis=1)
        for tc, t in zip(timed, times)
    ]
    if znormalize == "pooled":
        pooled = np.concatenate(all_feats, axis=0)
        mu = pooled.mean(axis=0)
        sd = pooled.std(axis=0)
        const = (np.ptp(pooled, axis=0) == 0) | ~(sd > 0)
        scale = np.where(const, np.inf, sd)  # constant column -> 0 everywhere
        all_feats = [(f - mu) / scale for f in all_feats]
    return all_feats, znormalize == "per_demo"


def _dtw_to_reference(all_feats, ref: int, window, per_demo: bool) -> tuple[list[np.ndarray], np.ndarray]:
    """DTW path and cost of every demo against the reference.

    Parameters
    ----------
    all_feats : list of ndarray, shape (T_k, D)
        Feature matrices per demo (:func:`_alignment_features`).
    ref : int
        Index of the reference demo.
    window : int or None
        Sakoe-Chiba band half-width in samples (:func:`dtw_path`).
    per_demo : bool
        Let :func:`dtw_path` z-normalise each sequence with its own statistics.

    Returns
    -------
    paths : list of ndarray of int64, shape (L_k, 2)
        ``(i_reference, j_demo)`` sample index pairs; the reference's own path is the diagonal.
    costs : ndarray, shape (K,)
        DTW costs (sum of squared feature distances along the path); 0 for the reference.
    """
    K = len(all_feats)
    f_ref = all_feats[ref]
    n_ref = f_ref.shape[0]
    paths, costs = [], np.zeros(K)
    for k in range(K):
        if k == ref:
            paths.append(np.repeat(np.arange(n_ref, dtype=np.int64)[:, None], 2, axis=1))
            continue
        p, c = dtw_path(f_ref, all_feats[k], window=window, znormalize=per_demo)
        paths.append(p)
        costs[k] = c
    return paths, costs


def _warp(values: np.ndarray, path: np.ndarray, mean: bool) -> np.ndarray:
    """One demo's samples on the reference time axis.

    Parameters
    ----------
    values : ndarray, shape (T_k, ...)
        The demo's samples of one channel.
    path : ndarray of int, shape (L, 2)
        DTW path ``(i_reference, j_demo)``, every reference index ``0..T-1`` at least once, in order.
    mean : bool
        Average the samples matched to each reference index (float64) instead of taking the first.

    Returns
    -------
    ndarray, shape (T, ...)
        Value per reference sample (``values``' dtype if not ``mean``).
    """
    i = path[:, 0]
    starts = np.flatnonzero(np.r_[True, i[1:] != i[:-1]])
    matched = values[path[:, 1]]
    if not mean:
        return matched[starts]
    counts = np.diff(np.r_[starts, len(i)]).reshape((-1,) + (1,) * (values.ndim - 1))
    return np.add.reduceat(matched.astype(np.float64), starts, axis=0) / counts


def _warp_to_reference(timed, times, paths, channels, ref: int, reduce: str):
    """Warp every channel and every demo's time onto the reference time axis.

    Parameters
    ----------
    timed : list of dict of str to ndarray
        Time-indexed channels per demo (:func:`_timed_channels`).
    times : list of ndarray, shape (T_k,)
        Sample times per demo (s).
    paths : list of ndarray of int64, shape (L_k, 2)
        DTW paths (:func:`_dtw_to_reference`).
    channels : list of str
        Channels to warp.
    ref : int
        Index of the reference demo.
    reduce : {"mean", "first"}
        How the samples matched to one reference sample are combined; integer and boolean
        channels always take the first.

    Returns
    -------
    out : dict of str to ndarray, shape (K, T, ...)
        Warped channels stacked over the demos.
    source_t : ndarray, shape (K, T)
        Each demo's own time (s) per reference sample; row ``ref`` is the reference's times.
    """
    K = len(timed)
    out = {}
    for name in channels:
        is_float = reduce == "mean" and any(_is_float(timed[k][name]) for k in range(K))
        out[name] = np.stack([_warp(timed[k][name], paths[k], is_float) for k in range(K)])
    source_t = np.stack([_warp(times[k], paths[k], reduce == "mean") for k in range(K)])
    source_t[ref] = times[ref]
    return out, source_t


def _resample_aligned(t, out, source_t, n_samples: int):
    """Resample the aligned demos to ``n_samples`` equally spaced times.

    Parameters
    ----------
    t : ndarray, shape (T,)
        The reference's sample times (s).
    out : dict of str to ndarray, shape (K, T, ...)
        Warped channels; floating-point ones are interpolated linearly, the others (labels) take
        the previous sample.
    source_t : ndarray, shape (K, T)
        Warped times (s), interpolated linearly.
    n_samples : int
        Number of output samples (>= 2).

    Returns
    -------
    t_new : ndarray, shape (n_samples,)
        ``n_samples`` times from ``t[0]`` to ``t[-1]`` (s).
    out : dict of str to ndarray, shape (K, n_samples, ...)
        The channels at ``t_new`` (the same dict, updated).
    source_t : ndarray, shape (K, n_samples)
        The warped times at ``t_new`` (s).

    Raises
    ------
    ValueError
        The reference has a single sample.
    """
    n_ref = t.shape[0]
    if n_ref < 2:
        raise ValueError("the reference demo has a single sample; it cannot be resampled to n_samples")
    t_new, source_t = resample(t, source_t, n_samples, axis=1)
    for name, arr in out.items():
        if np.issubdtype(arr.dtype, np.floating):
            out[name] = resample(t, arr, n_samples, axis=1)[1]
        else:  # labels: previous sample
            idx = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, n_ref - 1)
            out[name] = arr[:, idx]
    return t_new, out, source_t
