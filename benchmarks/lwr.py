"""LWR speed: 15 000 training rows x 5 000 queries (the issue's goal: seconds).

Run: ``.venv/bin/python benchmarks/lwr.py [--n-train 15000] [--n-query 5000] [--dims 5]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lfd.policies import LWR


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n-train", type=int, default=15000)
    ap.add_argument("--n-query", type=int, default=5000)
    ap.add_argument("--dims", type=int, default=5, help="input dimensions (5 = s_p of the paper)")
    ap.add_argument("--bandwidth", type=float, default=0.3)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    X = rng.standard_normal((a.n_train, a.dims))
    y = np.sin(X).sum(axis=1) + 0.05 * rng.standard_normal(a.n_train)
    Q = rng.standard_normal((a.n_query, a.dims))
    m = LWR(bandwidth=a.bandwidth)
    t0 = time.perf_counter()
    m.fit(X, y)
    t_fit = time.perf_counter() - t0
    times = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        p = m.predict(Q)
        times.append(time.perf_counter() - t0)
    rmse = float(np.sqrt(np.mean((p - np.sin(Q).sum(axis=1)) ** 2)))
    print(f"LWR {a.n_train} train x {a.n_query} queries, {a.dims}-D, bandwidth {a.bandwidth}:")
    print(
        f"  fit {t_fit:.3f} s, predict min {min(times):.3f} s / median {np.median(times):.3f} s "
        f"over {a.repeats} runs (goal: seconds); test RMSE {rmse:.4f}"
    )


if __name__ == "__main__":
    main()
