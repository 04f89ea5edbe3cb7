"""Speed of lfd.align.dtw_path against dtaidistance's C implementation.

Compares, on the same random-walk inputs in the same run (timings on a shared
machine are noisy, so only ratios measured together mean anything):

* ``lfd.align.dtw_path`` (optimal path + cost; numba, compile time excluded);
* dtaidistance ``dtw_ndim.warping_paths(a, b, use_c=True)`` followed by
  ``dtw.best_path(paths)`` -- the way to get a path from dtaidistance;
* dtaidistance ``dtw_ndim.distance_fast`` -- distance only (no path), the
  practical floor.

It also checks that our cost equals dtaidistance's distance squared.

Usage::

    python benchmarks/dtw.py --n 5000 --m 6000 --d 6 --repeat 3
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from lfd.align import dtw_path

GOAL = 2.0  # required speed-up over warping_paths + best_path


def best_time(fn, repeat):
    """Minimum wall time of ``repeat`` calls and the last result."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5000, help="length of the first sequence")
    ap.add_argument("--m", type=int, default=6000, help="length of the second sequence")
    ap.add_argument("--d", type=int, default=6, help="number of channels")
    ap.add_argument("--repeat", type=int, default=3, help="timed repetitions (minimum is reported)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--window", type=int, default=None, help="optional Sakoe-Chiba half-width")
    args = ap.parse_args(argv)

    try:
        from dtaidistance import dtw as dtai_dtw
        from dtaidistance import dtw_ndim
    except ImportError:
        print("dtaidistance is not installed: pip install dtaidistance", file=sys.stderr)
        return 2

    rng = np.random.default_rng(args.seed)
    a = np.cumsum(rng.standard_normal((args.n, args.d)), axis=0)
    b = np.cumsum(rng.standard_normal((args.m, args.d)), axis=0)
    # dtaidistance's window w allows |i - j| < w (equal lengths); ours allows |i - j| <= w
    dwin = None if args.window is None else args.window + 1
    print(f"inputs: random walks a {a.shape}, b {b.shape}; window={args.window}; repeat={args.repeat}")

    # warm up (numba compile / cache load; dtaidistance C import)
    dtw_path(a[:10], b[:10], window=args.window)
    dtw_ndim.distance_fast(a[:10], b[:10])

    t_ours, (path, cost) = best_time(lambda: dtw_path(a, b, window=args.window), args.repeat)

    def dtai_path():
        d, paths = dtw_ndim.warping_paths(a, b, window=dwin, use_c=True)
        return d, dai_best(paths)

    dai_best = dtai_dtw.best_path
    t_wp, (d_wp, path_wp) = best_time(dtai_path, args.repeat)
    t_fast, d_fast = best_time(lambda: dtw_ndim.distance_fast(a, b, window=dwin), args.repeat)

    path_wp = np.asarray(path_wp)
    cost_their_path = float(((a[path_wp[:, 0]] - b[path_wp[:, 1]]) ** 2).sum())
    rel = abs(cost - d_fast**2) / max(d_fast**2, 1e-300)
    print(f"lfd.align.dtw_path                  : {t_ours:8.3f} s   cost = {cost:.10g}  (path length {len(path)})")
    print(
        f"dtaidistance warping_paths+best_path: {t_wp:8.3f} s   dist^2 = {d_wp**2:.10g}  (path length {len(path_wp)})"
    )
    print(f"dtaidistance distance_fast (no path): {t_fast:6.3f} s   dist^2 = {d_fast**2:.10g}")
    print(f"speed-up vs warping_paths+best_path : {t_wp / t_ours:6.2f}x   (goal >= {GOAL:g}x)")
    print(f"time relative to distance_fast      : {t_ours / t_fast:6.2f}x")
    print(
        f"cost vs distance_fast^2: relative difference {rel:.2e}; "
        f"dtaidistance path's summed cost {cost_their_path:.10g}"
    )
    ok_cost = rel < 1e-9
    ok_speed = t_wp / t_ours >= GOAL
    print(f"cost agrees with dtaidistance: {'yes' if ok_cost else 'NO'}")
    print(f"2x goal met: {'yes' if ok_speed else 'NO'}")
    return 0 if ok_cost else 1


if __name__ == "__main__":
    raise SystemExit(main())
