"""Tests of lfd.align: DTW against brute force, dtaidistance and known warps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from lfd.align import AlignedDemos, align_demos, dtw_path, resample, znormalize_sequence
from lfd.data import Demo

HSET = settings(max_examples=150, deadline=None)


# ----------------------------------------------------------------- helpers
def brute_force_cost(a, b, window=None):
    """Plain-Python O(NM) DTW (squared Euclidean local cost) on the band |i-j| <= w."""
    a = np.atleast_2d(np.asarray(a, float).T).T
    b = np.atleast_2d(np.asarray(b, float).T).T
    n, m = len(a), len(b)
    w = max(n, m) if window is None else max(window, abs(n - m))
    C = [[math.inf] * m for _ in range(n)]
    for i in range(n):
        for j in range(m):
            if abs(i - j) > w:
                continue
            c = float(sum((x - y) ** 2 for x, y in zip(a[i], b[j])))
            if i == 0 and j == 0:
                C[i][j] = c
                continue
            best = math.inf
            if i > 0 and j > 0:
                best = min(best, C[i - 1][j - 1])
            if i > 0:
                best = min(best, C[i - 1][j])
            if j > 0:
                best = min(best, C[i][j - 1])
            C[i][j] = best + c
    return C[n - 1][m - 1]


def check_path(path, n, m, window=None):
    assert isinstance(path, np.ndarray) and path.dtype == np.int64
    assert path.ndim == 2 and path.shape[1] == 2
    assert tuple(path[0]) == (0, 0)
    assert tuple(path[-1]) == (n - 1, m - 1)
    steps = {tuple(s) for s in np.diff(path, axis=0)}
    assert steps <= {(1, 0), (0, 1), (1, 1)}, steps
    if window is not None:
        w = max(window, abs(n - m))
        assert np.all(np.abs(path[:, 0] - path[:, 1]) <= w)


def path_cost(a, b, path):
    a = np.asarray(a, float).reshape(len(a), -1)
    b = np.asarray(b, float).reshape(len(b), -1)
    return float(((a[path[:, 0]] - b[path[:, 1]]) ** 2).sum())


def seq(max_len=8, max_dim=3, ints=False):
    elems = (
        st.integers(-3, 3).map(float)  # many ties
        if ints
        else st.floats(-10, 10, allow_nan=False, allow_infinity=False, width=64)
    )
    return st.tuples(st.integers(1, max_len), st.integers(1, max_len), st.integers(1, max_dim)).flatmap(
        lambda s: st.tuples(
            hnp.arrays(np.float64, (s[0], s[2]), elements=elems),
            hnp.arrays(np.float64, (s[1], s[2]), elements=elems),
        )
    )


# ------------------------------------------------------------ dtw_path core
def test_docstring_example():
    path, cost = dtw_path([0.0, 1.0, 2.0], [0.0, 0.0, 1.0, 2.0])
    assert path.tolist() == [[0, 0], [0, 1], [1, 2], [2, 3]]
    assert cost == 0.0


@HSET
@given(seq(), st.booleans())
def test_matches_brute_force(ab, ints):
    a, b = ab
    if ints:
        a, b = np.round(a / 3), np.round(b / 3)
    path, cost = dtw_path(a, b)
    check_path(path, len(a), len(b))
    ref = brute_force_cost(a, b)
    assert cost == pytest.approx(ref, rel=1e-12, abs=1e-12)
    assert path_cost(a, b, path) == pytest.approx(cost, rel=1e-12, abs=1e-12)


@HSET
@given(seq(max_len=10), st.integers(0, 6))
def test_window_matches_banded_brute_force(ab, window):
    a, b = ab
    path, cost = dtw_path(a, b, window=window)
    check_path(path, len(a), len(b), window=window)
    assert cost == pytest.approx(brute_force_cost(a, b, window=window), rel=1e-12, abs=1e-12)
    assert path_cost(a, b, path) == pytest.approx(cost, rel=1e-12, abs=1e-12)
    # a band can only increase the cost
    assert cost >= dtw_path(a, b)[1] - 1e-9 * (1 + cost)


@HSET
@given(seq())
def test_symmetric(ab):
    a, b = ab
    pab, cab = dtw_path(a, b)
    pba, cba = dtw_path(b, a)
    assert cab == pytest.approx(cba, rel=1e-12, abs=1e-12)


def _surjective_warp(rng, length, n):
    """Non-decreasing map {0..n-1} -> {0..length-1}, onto, steps in {0, 1}."""
    steps = np.zeros(n - 1, dtype=int)
    steps[rng.choice(n - 1, size=length - 1, replace=False)] = 1
    return np.concatenate([[0], np.cumsum(steps)]).astype(int)


@st.composite
def warped_pair(draw):
    length = draw(st.integers(1, 12))
    d = draw(st.integers(1, 3))
    na = draw(st.integers(length, length + 8))
    nb = draw(st.integers(length, length + 8))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    ia = _surjective_warp(rng, length, na)
    ib = _surjective_warp(rng, length, nb)
    base = np.cumsum(rng.normal(size=(length, d)), axis=0)
    return base, ia, ib


@settings(max_examples=150, deadline=None)
@given(warped_pair())
def test_recovers_known_warp(case):
    """a = s[ia], b = s[ib] with monotone onto maps: cost 0 and a path that follows the warp."""
    base, ia, ib = case
    a, b = base[ia], base[ib]
    path, cost = dtw_path(a, b)
    check_path(path, len(a), len(b))
    assert cost == pytest.approx(0.0, abs=1e-20)
    # distinct base samples: every matched pair is the same underlying sample
    assert np.array_equal(ia[path[:, 0]], ib[path[:, 1]])


def test_recovers_smooth_time_warp():
    """A sequence against a resampled, monotonically time-warped copy of itself."""
    n = 400
    u = np.linspace(0, 1, n)
    s = np.c_[np.sin(3 * np.pi * u), np.cos(2 * np.pi * u) + u]
    # b[j] = s(g(j)) with g a monotone warp that hits every sample of a
    g = np.floor((np.linspace(0, 1, 700) ** 1.5) * (n - 1) + 1e-9).astype(int)
    g = np.maximum.accumulate(g)
    assert np.array_equal(np.unique(g), np.arange(n))
    path, cost = dtw_path(s, s[g])
    assert cost == pytest.approx(0.0, abs=1e-18)
    np.testing.assert_array_equal(path, np.c_[g, np.arange(len(g))])


def test_identity_is_diagonal():
    a = np.cumsum(np.random.default_rng(1).normal(size=(50, 2)), axis=0)
    path, cost = dtw_path(a, a)
    assert cost == 0.0
    np.testing.assert_array_equal(path, np.c_[np.arange(50), np.arange(50)])


def test_tie_breaking_prefers_diagonal():
    # all-equal sequences: every path costs 0; the rule picks diagonals first
    path, cost = dtw_path(np.zeros(3), np.zeros(5))
    assert cost == 0.0
    assert path.tolist() == [[0, 0], [0, 1], [0, 2], [1, 3], [2, 4]]


def test_one_dimensional_equals_column():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=20), rng.normal(size=31)
    p1, c1 = dtw_path(a, b)
    p2, c2 = dtw_path(a[:, None], b[:, None])
    assert c1 == c2
    np.testing.assert_array_equal(p1, p2)


def test_length_one_sequences():
    path, cost = dtw_path([[1.0, 2.0]], [[1.0, 2.0], [2.0, 2.0], [3.0, 2.0]])
    assert path.tolist() == [[0, 0], [0, 1], [0, 2]]
    assert cost == pytest.approx(0 + 1 + 4)


def test_window_widened_to_length_difference():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(5, 2)), rng.normal(size=(12, 2))
    p0, c0 = dtw_path(a, b, window=0)
    p7, c7 = dtw_path(a, b, window=7)
    assert c0 == c7
    np.testing.assert_array_equal(p0, p7)
    check_path(p0, 5, 12, window=7)


def test_huge_window_equals_unbanded():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(30, 3)), rng.normal(size=(25, 3))
    p1, c1 = dtw_path(a, b, window=10_000)
    p2, c2 = dtw_path(a, b)
    assert c1 == c2
    np.testing.assert_array_equal(p1, p2)


# ----------------------------------------------------------------- dtaidistance
try:  # a test-only dependency: skip just these tests without it
    from dtaidistance import dtw as dtai_dtw
    from dtaidistance import dtw_ndim
except ImportError:  # pragma: no cover
    dtai_dtw = dtw_ndim = None
needs_dtai = pytest.mark.skipif(dtw_ndim is None, reason="dtaidistance not installed")


@needs_dtai
@settings(max_examples=60, deadline=None)
@given(seq(max_len=15, max_dim=4))
def test_agrees_with_dtaidistance_squared(ab):
    a, b = ab
    _, cost = dtw_path(a, b)
    d = dtw_ndim.distance(a, b, use_c=False)
    assert cost == pytest.approx(d**2, rel=1e-9, abs=1e-9)


@needs_dtai
def test_agrees_with_dtaidistance_c_and_paths():
    rng = np.random.default_rng(5)
    for n, m, d in [(40, 55, 3), (100, 80, 6), (7, 7, 1)]:
        a = np.cumsum(rng.normal(size=(n, d)), axis=0)
        b = np.cumsum(rng.normal(size=(m, d)), axis=0)
        path, cost = dtw_path(a, b)
        dist, paths = dtw_ndim.warping_paths(a, b, use_c=True)
        assert cost == pytest.approx(dtw_ndim.distance_fast(a, b) ** 2, rel=1e-10)
        assert cost == pytest.approx(dist**2, rel=1e-10)
        their = np.array(dtai_dtw.best_path(paths))
        # both paths are optimal: the same summed local cost
        assert path_cost(a, b, their) == pytest.approx(cost, rel=1e-10)


@needs_dtai
@pytest.mark.parametrize("window", [0, 1, 3, 10])
def test_window_agrees_with_dtaidistance_equal_lengths(window):
    # for equal lengths dtaidistance allows |i - j| < window, ours |i - j| <= window
    rng = np.random.default_rng(6)
    a, b = rng.normal(size=(30, 2)), rng.normal(size=(30, 2))
    _, cost = dtw_path(a, b, window=window)
    d = dtw_ndim.distance(a, b, window=window + 1, use_c=False)
    assert cost == pytest.approx(d**2, rel=1e-10)


@needs_dtai
def test_one_dimensional_agrees_with_dtaidistance():
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=60), rng.normal(size=45)
    assert dtw_path(a, b)[1] == pytest.approx(dtai_dtw.distance(a, b) ** 2, rel=1e-10)


# ------------------------------------------------------------------ znormalize
def test_znormalize_constant_channel_no_nan():
    a = np.c_[np.full(20, 3.0), np.linspace(0, 1, 20)]
    b = np.c_[np.full(15, 0.1), np.linspace(0, 1, 15) ** 2]
    z = znormalize_sequence(b)
    assert np.all(z[:, 0] == 0.0) and np.all(np.isfinite(z))
    path, cost = dtw_path(a, b, znormalize=True)
    assert np.isfinite(cost)
    check_path(path, 20, 15)


def test_znormalize_is_per_sequence_per_channel():
    rng = np.random.default_rng(8)
    a, b = rng.normal(size=(30, 2)), rng.normal(size=(40, 2))
    p1, c1 = dtw_path(a, b, znormalize=True)
    # affine change of each channel of each sequence separately changes nothing
    p2, c2 = dtw_path(a * [3.0, 0.01] + [5.0, -2.0], b * [0.5, 7.0] - 1.0, znormalize=True)
    assert c1 == pytest.approx(c2, rel=1e-9)
    np.testing.assert_array_equal(p1, p2)
    za = (a - a.mean(0)) / a.std(0)
    zb = (b - b.mean(0)) / b.std(0)
    assert dtw_path(za, zb)[1] == pytest.approx(c1, rel=1e-12)


# -------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "a, b, kwargs, match",
    [
        (np.zeros((0, 2)), np.zeros((3, 2)), {}, r"a is empty"),
        (np.zeros((3, 2)), np.zeros((0, 2)), {}, r"b is empty"),
        (np.zeros((3, 0)), np.zeros((3, 0)), {}, r"a has 0 channels"),
        ([1.0, np.nan, 2.0], [1.0, 2.0], {}, r"a contains 1 non-finite.*sample 1"),
        ([1.0, 2.0], [1.0, np.inf], {}, r"b contains 1 non-finite"),
        (np.zeros((3, 2)), np.zeros((4, 3)), {}, r"same number of channels.*2.*3"),
        (np.zeros((3, 2, 2)), np.zeros((4, 2)), {}, r"a must have shape"),
        ([1.0, 2.0], [1.0, 2.0], {"window": -1}, r"window must be .*non-negative.*-1"),
        ([1.0, 2.0], [1.0, 2.0], {"window": 2.5}, r"window must be"),
        ([1.0, 2.0], [1.0, 2.0], {"window": True}, r"window must be"),
        (["x", "y"], [1.0, 2.0], {}, r"a must be a numeric array"),
    ],
)
def test_bad_input(a, b, kwargs, match):
    with pytest.raises(ValueError, match=match):
        dtw_path(a, b, **kwargs)


def test_overflow_is_reported():
    with pytest.raises(ValueError, match="overflow"):
        dtw_path([1e200, -1e200], [-1e200, 1e200])


# ------------------------------------------------------------------ resample
def test_resample_linear_exact_and_trailing_shape():
    t = np.sort(np.random.default_rng(9).uniform(0, 2, 50))
    v = np.stack([2 * t + 1, -t], axis=1)[:, :, None] * np.ones((1, 1, 3))  # (50, 2, 3)
    t_new, v_new = resample(t, v, 17)
    assert t_new.shape == (17,) and v_new.shape == (17, 2, 3)
    assert t_new[0] == t[0] and t_new[-1] == t[-1]
    np.testing.assert_allclose(v_new[:, 0, 1], 2 * t_new + 1, rtol=1e-12)
    np.testing.assert_allclose(v_new[:, 1, 2], -t_new, rtol=1e-12, atol=1e-14)
    # axis argument
    t2, v2 = resample(t, np.moveaxis(v, 0, 1), 17, axis=1)
    np.testing.assert_allclose(np.moveaxis(v2, 1, 0), v_new)


@pytest.mark.parametrize(
    "t, values, n, match",
    [
        ([0.0, 1.0, 1.0], [1, 2, 3], 5, "strictly increasing"),
        ([0.0], [1], 5, "at least 2"),
        ([0.0, 1.0], [1, 2, 3], 5, "values has 3 samples"),
        ([0.0, 1.0], [1, 2], 1, "n_samples"),
        ([0.0, 1.0], [1, 2], 2.5, "n_samples"),
    ],
)
def test_resample_errors(t, values, n, match):
    with pytest.raises(ValueError, match=match):
        resample(t, values, n)


# --------------------------------------------------------------- align_demos
def _signal(u):
    """Position (N, 2) and a force (N, 2) as functions of the motion phase u in [0, 1]."""
    x = np.c_[np.sin(2 * np.pi * u), 0.5 * np.cos(3 * np.pi * u) + u]
    f = np.c_[5.0 + 3.0 * u**2, -2.0 * np.sin(np.pi * u)]
    return x, f


def _demo(duration, n, warp=lambda s: s, delay=0.0):
    """Demo of the motion played with time warp ``warp`` after a hold of ``delay`` s."""
    t = np.linspace(0.0, duration, n)
    s = np.clip((t - delay) / (duration - delay), 0.0, 1.0)
    u = warp(s)
    x, f = _signal(u)
    return {"t_s": t, "x_m": x, "f_N": f, "phase": (u > 0.5).astype(np.int64)}, u


def test_align_shifted_stretched_copies_are_near_identical():
    ref, u0 = _demo(1.0, 400)
    slow, _ = _demo(1.8, 650, warp=lambda s: s**1.4)
    late, _ = _demo(1.2, 500, delay=0.25)
    al = align_demos([ref, slow, late], features=["x_m"], channels=["x_m", "f_N", "phase"])
    assert isinstance(al, AlignedDemos)
    assert al.reference == 0 and al.n_demos == 3 and al.n_samples == 400
    np.testing.assert_array_equal(al.t, ref["t_s"])
    assert al.channels["x_m"].shape == (3, 400, 2)
    assert al.channels["f_N"].shape == (3, 400, 2)
    # per-sample motion of the reference is ~0.016 m: warped copies agree well within that
    for name in ("x_m", "f_N"):
        err = np.abs(al.channels[name][1:] - al.channels[name][0]).max()
        assert err < 0.03, (name, err)
    # unaligned, the demos are far apart (the test is not trivial)
    assert np.abs(slow["x_m"][np.linspace(0, 649, 400).astype(int)] - ref["x_m"]).max() > 0.3
    assert al.channels["phase"].dtype.kind == "i"
    assert np.mean(al.channels["phase"][1:] != al.channels["phase"][0]) < 0.01
    # source_t recovers the inverse time warp of the slow demo: t' = 1.8 * u**(1/1.4)
    expected = 1.8 * u0 ** (1 / 1.4)
    assert np.abs(al.source_t[1] - expected)[5:].max() < 0.03
    assert al.costs[0] == 0.0 and np.all(al.costs[1:] >= 0)
    np.testing.assert_array_equal(al.paths[0], np.c_[np.arange(400), np.arange(400)])
    for k, n in enumerate([400, 650, 500]):
        check_path(al.paths[k], 400, n)


def test_align_demo_objects_resample_and_as_demos():
    rng = np.random.default_rng(10)
    demos = []
    for k, (dur, n) in enumerate([(1.0, 300), (1.3, 420), (0.9, 260)]):
        d, _ = _demo(dur, n, warp=lambda s, p=1 + 0.2 * k: s**p)
        x = d["x_m"]
        demos.append(
            Demo(
                "sculpt",
                {
                    "t_s": d["t_s"],
                    "x_m": x,
                    "xd_m_s": np.gradient(x, d["t_s"], axis=0),
                    "xdd_m_s2": rng.normal(size=x.shape) * 1e-3,
                    "f_N": d["f_N"],
                },
            ).validate()
        )
    # default features: every float channel except t_s
    assert align_demos(demos[:2]).features == ["x_m", "xd_m_s", "xdd_m_s2", "f_N"]
    # velocities scale with the pace and xdd is noise: align on position and force only
    al = align_demos(demos, reference=1, n_samples=100, features=["x_m", "f_N"])
    assert al.reference == 1
    assert al.t.shape == (100,)
    assert al.t[0] == 0.0 and al.t[-1] == pytest.approx(1.3)
    assert set(al.channels) == {"x_m", "xd_m_s", "xdd_m_s2", "f_N"}
    assert al.features == ["x_m", "f_N"]
    assert al.channels["x_m"].shape == (3, 100, 2)
    assert al.source_t.shape == (3, 100)
    np.testing.assert_allclose(al.source_t[1], al.t)
    assert np.all(np.diff(al.source_t, axis=1) >= -1e-12)
    assert np.abs(al.channels["x_m"] - al.channels["x_m"][1]).max() < 0.05
    out = al.as_demos()
    assert len(out) == 3
    np.testing.assert_array_equal(out[2]["t_s"], al.t)
    np.testing.assert_array_equal(out[2]["f_N"], al.channels["f_N"][2])
    # a negative reference counts from the end
    assert align_demos(demos, reference=-2, features=["x_m"]).reference == 1


def test_align_warped_value_is_mean_of_matched_samples():
    ref = {"t_s": np.arange(3.0), "x": np.array([0.0, 1.0, 2.0])}
    other = {"t_s": np.arange(5.0), "x": np.array([0.0, 1.0, 1.0, 1.0, 2.0]), "y": np.arange(5.0)}
    ref["y"] = np.zeros(3)
    al = align_demos([ref, other], features=["x"], channels=["y"], znormalize=False)
    assert al.paths[1].tolist() == [[0, 0], [1, 1], [1, 2], [1, 3], [2, 4]]
    np.testing.assert_allclose(al.channels["y"][1], [0.0, 2.0, 4.0])
    np.testing.assert_allclose(al.source_t[1], [0.0, 2.0, 4.0])
    first = align_demos([ref, other], features=["x"], channels=["y"], znormalize=False, reduce="first")
    np.testing.assert_allclose(first.channels["y"][1], [0.0, 1.0, 4.0])
    np.testing.assert_allclose(first.source_t[1], [0.0, 1.0, 4.0])
    with pytest.raises(ValueError, match="reduce"):
        align_demos([ref, other], reduce="median")


def test_align_single_demo():
    d, _ = _demo(1.0, 50)
    al = align_demos([d])
    np.testing.assert_array_equal(al.channels["x_m"][0], d["x_m"])
    assert al.costs.tolist() == [0.0]


def test_align_znormalize_modes_balance_units():
    ref, _ = _demo(1.0, 200)
    other, _ = _demo(1.4, 260, warp=lambda s: s**1.3)
    for mode in (True, "pooled", "per_demo", False):
        al = align_demos([ref, other], znormalize=mode, features=["x_m", "f_N"])
        assert np.isfinite(al.costs).all()
    with pytest.raises(ValueError, match="znormalize"):
        align_demos([ref, other], znormalize="global")


def _two():
    return [_demo(1.0, 30)[0], _demo(1.2, 40)[0]]


@pytest.mark.parametrize(
    "make, kwargs, match",
    [
        (lambda: [], {}, "at least one"),
        (_two, {"reference": 2}, r"reference=2 is out of range for 2"),
        (_two, {"reference": -3}, "out of range"),
        (_two, {"reference": 0.5}, "reference must be an integer"),
        (_two, {"features": ["x_m", "q_rad"]}, r"unknown channel name\(s\) \['q_rad'\] in features.*'f_N'.*'x_m'"),
        (_two, {"channels": ["nope"]}, r"unknown channel.*channels.*available|unknown channel.*'x_m'"),
        (_two, {"channels": ["t_s"]}, "time channel"),
        (_two, {"n_samples": 1}, "n_samples"),
        (_two, {"window": -2}, "window"),
        (lambda: [_two()[0], {"x_m": np.zeros((5, 2))}], {}, r"demos\[1\] has no time channel 't_s'"),
        (lambda: [_two()[0], 3], {}, r"demos\[1\] is a int"),
        (lambda: _two()[0], {}, "single demonstration"),
    ],
)
def test_align_errors(make, kwargs, match):
    with pytest.raises(ValueError, match=match):
        align_demos(make(), **kwargs)


def test_align_nan_is_reported():
    demos = _two()
    demos[1]["f_N"][7, 1] = np.nan
    with pytest.raises(ValueError, match=r"demos\[1\]: channel 'f_N' contains 1 NaN.*\(7, 1\)"):
        align_demos(demos)


def test_align_mismatched_trailing_shapes():
    demos = _two()
    demos[1]["f_N"] = np.zeros((40, 3))
    with pytest.raises(ValueError, match="different trailing shapes"):
        align_demos(demos, features=["x_m"])
