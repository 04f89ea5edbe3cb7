"""LWPR speed on the library's cross2d example (goal: <= 50 us per update).

Protocol of ``matlab/test_lwpr_2D.m`` in the LWPR 1.2.6 C library (Klanke and
Vijayakumar; the github.com/ipab-slmc/lwpr tree): 500 noisy training points,
20 epochs of fresh permutations (10 000 updates), 41 x 41 test grid. The C
library itself, built with -O2 and run single-threaded on this machine type,
takes about 2.6-4.8 us per update and 0.63 us per query.

Run: ``.venv/bin/python benchmarks/lwpr.py [--repeats 5]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lfd.policies import LWPR

GOAL_US = 50.0


def cross2d(X):
    x1, x2 = X[:, 0], X[:, 1]
    return np.maximum.reduce([np.exp(-10 * x1**2), np.exp(-50 * x2**2), 1.25 * np.exp(-5 * (x1**2 + x2**2))])


def run_once(seed=1):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (500, 2))
    y = cross2d(X) + 0.1 * rng.standard_normal(500)
    perms = [rng.permutation(500) for _ in range(20)]
    m = LWPR(init_D=25, init_alpha=250, w_gen=0.2, diag_only=False, meta=True, meta_rate=250)
    t0, c0 = time.perf_counter(), time.process_time()
    for p in perms:
        m.partial_fit(X[p], y[p])
    t_upd, c_upd = time.perf_counter() - t0, time.process_time() - c0
    g = np.arange(-1, 1.0001, 0.05)
    A, B = np.meshgrid(g, g, indexing="ij")
    Xt = np.c_[A.ravel(), B.ravel()]
    c0 = time.process_time()
    yp = m.predict(Xt, cutoff=0.001)
    c_pred = time.process_time() - c0
    Yt = cross2d(Xt)
    nmse = float(np.mean((Yt - yp) ** 2) / Yt.var())
    return (t_upd / 10000 * 1e6, c_upd / 10000 * 1e6, c_pred / len(Xt) * 1e6, nmse, int(m.n_receptive_fields_[0]))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    run_once()  # compile / load the numba cache
    warm = time.perf_counter() - t0
    res = [run_once() for _ in range(a.repeats)]
    wall = np.array([r[0] for r in res])
    cpu = np.array([r[1] for r in res])
    pred = np.array([r[2] for r in res])
    print(
        f"LWPR cross2d (10 000 updates in 20 partial_fit calls of 500 rows, final {res[0][4]} RFs, "
        f"test nMSE {res[0][3]:.4f}); first run incl. JIT/cache load {warm:.2f} s"
    )
    print(
        f"  ours : {np.median(wall):.2f} us/update wall (median of {a.repeats}, min {wall.min():.2f}); "
        f"{np.median(cpu):.2f} us/update CPU (min {cpu.min():.2f}); "
        f"{np.median(pred):.2f} us/query predict CPU"
    )
    print(
        f"  goal : <= {GOAL_US:.0f} us/update -> {'met' if np.median(wall) <= GOAL_US else 'NOT met'} "
        "(wall clock; on a shared machine the CPU time is the steadier number)"
    )
    print("  C library (notes): 2.6-4.8 us/update, 0.63-0.65 us/query")


if __name__ == "__main__":
    main()
