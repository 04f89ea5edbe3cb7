"""Accuracy and speed benchmark of :func:`lfd.registration.tps_rpm`.

Synthetic rope (S-curve, 1.30 m, 200 points) and towel (68 x 42 cm height
field, 25 x 16 grid = 400 points) clouds under known warps with analytic
Jacobians (rope: length scaling 130 -> 160 / 200 cm, in-plane arc bend R = 0.6 m,
scale + bend; towel: 76 x 45, 90 x 42, cylindrical drape R = 0.4 m, scale +
drape) and five target variants (clean, 2 mm noise, 20 % uniform outliers,
resampled to another point count, all combined); every target is row-permuted.
Constructed like the cases on which the Berkeley reference TPS-RPM (the public
repositories joschu/rapprentice and rll/lfd, whose ``lfd/lfmd`` code is that of
Lee et al., ICRA 2015) was run to get the reference numbers below; those case
data are not part of this repository, so numbers are comparable, not identical.

Printed per case: mean / max error ``||f(x_i) - phi(x_i)||`` against the
known warp (mm), mean distance of ``f(x_i)`` to the true deformed object
(surface distance, mm), Jacobian errors (relative ``||dJ v|| / ||J v||`` along
the object and normal to it, at 7 query points: 5 on the object, 2 5 cm above
it), and time (single BLAS thread, median of ``--repeat`` calls: wall and process
CPU time; goals are judged on CPU time because wall time on a shared machine
also counts the other jobs).  Then a
summary against the goals of issue 19 (every group within 5 % of the
Berkeley reference's mean error, the 20 % outlier groups at least 3x better,
time at most 1.2x the reference's), the earlier goals of issue 4 for
comparison, the measured reasons for the randomly resampled towel's error, a
table of regular resamplings at 0.5x and 2x the points, and (``--ablation``)
the group means with each change of issue 19 put back.

Run::

    .venv/bin/python benchmarks/registration.py            # all 40 cases
    .venv/bin/python benchmarks/registration.py --quick    # clean + outliers only
    .venv/bin/python benchmarks/registration.py --ablation # + where the error comes from
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from lfd.registration import tps_rpm  # noqa: E402

SEED = 20150526

# ----------------------------------------------------------------- objects
ROPE_L = 1.30
ROPE_C = np.array([0.60, 0.0])
TOWEL_W, TOWEL_H = 0.68, 0.42


class Rope:
    """S-curve centre line (u, 0.18 sin 2 pi u) scaled to 1.30 m arclength."""

    def __init__(self):
        u = np.linspace(0.0, 1.0, 20001)
        xy = np.c_[u, 0.18 * np.sin(2 * np.pi * u)]
        seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        s = np.r_[0.0, np.cumsum(seg)]
        self.scale = ROPE_L / s[-1]
        self._u, self._s = u, s * self.scale  # arclength table

    def param_from_arclength(self, s):
        return np.interp(s, self._s, self._u)

    def point(self, u):
        u = np.asarray(u, dtype=float)
        x = u * self.scale
        y = 0.18 * np.sin(2 * np.pi * u) * self.scale
        z = 0.005 + 0.002 * np.sin(2 * np.pi * 3.0 * u)
        c = np.array([0.5 * self.scale, 0.0])
        return np.c_[x - c[0] + ROPE_C[0], y + ROPE_C[1], z]

    def tangent(self, u):
        h = 1e-6
        d = self.point(np.asarray(u) + h) - self.point(np.asarray(u) - h)
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def normal(self, u):
        return np.tile([0.0, 0.0, 1.0], (np.size(u), 1))

    def sample(self, n, offset=0.0):
        s = (np.arange(n) + offset) / (n - 1 + 2 * offset) * ROPE_L if offset else np.linspace(0, ROPE_L, n)
        return self.param_from_arclength(s)


class Towel:
    """68 x 42 cm height field: 3 mm + 6 Gaussian bumps (6-15 mm) + 3 mm wrinkle."""

    def __init__(self, rng):
        self.bc = np.c_[rng.uniform(-0.3, 0.3, 6), rng.uniform(-0.18, 0.18, 6)]
        self.ba = rng.uniform(0.006, 0.015, 6)
        self.bs = rng.uniform(0.04, 0.09, 6)
        self.c = np.array([0.60, 0.0])

    def height(self, u, v):
        u = np.asarray(u, dtype=float)[..., None]
        v = np.asarray(v, dtype=float)[..., None]
        bumps = self.ba * np.exp(-((u - self.bc[:, 0]) ** 2 + (v - self.bc[:, 1]) ** 2) / (2 * self.bs**2))
        u, v = u[..., 0], v[..., 0]
        return 0.003 + bumps.sum(-1) + 0.003 * np.sin(2 * np.pi * u / 0.17 + 1.3 * v)

    def point(self, uv):
        uv = np.atleast_2d(uv)
        u, v = uv[:, 0], uv[:, 1]
        return np.c_[u + self.c[0], v + self.c[1], self.height(u, v)]

    def tangent(self, uv):
        h = 1e-6
        d = self.point(uv + [h, 0]) - self.point(uv - [h, 0])
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def normal(self, uv):
        h = 1e-6
        du = self.point(uv + [h, 0]) - self.point(uv - [h, 0])
        dv = self.point(uv + [0, h]) - self.point(uv - [0, h])
        nrm = np.cross(du, dv)
        return nrm / np.linalg.norm(nrm, axis=1, keepdims=True)

    def grid(self, nu=25, nv=16):
        U, V = np.meshgrid(np.linspace(-TOWEL_W / 2, TOWEL_W / 2, nu), np.linspace(-TOWEL_H / 2, TOWEL_H / 2, nv))
        return np.c_[U.ravel(), V.ravel()]


# ------------------------------------------------------------------- warps
@dataclass
class Warp:
    name: str
    c: np.ndarray  # centre (source centroid)
    S: np.ndarray  # (3,) diagonal scale applied first
    bend: str | None = None  # "arc" (rope, in-plane) or "drape" (towel)
    R: float = 0.6

    def _bend(self, p):
        if self.bend is None:
            return p, np.broadcast_to(np.eye(3), (len(p), 3, 3)).copy()
        out = p.copy()
        J = np.broadcast_to(np.eye(3), (len(p), 3, 3)).copy()
        R = self.R
        if self.bend == "arc":  # x-axis -> arc of radius R curving towards +y
            u, v = p[:, 0], p[:, 1]
            th = u / R
            rho = R - v
            out[:, 0] = rho * np.sin(th)
            out[:, 1] = R - rho * np.cos(th)
            J[:, 0, 0] = rho / R * np.cos(th)
            J[:, 0, 1] = -np.sin(th)
            J[:, 1, 0] = rho / R * np.sin(th)
            J[:, 1, 1] = np.cos(th)
        else:  # drape about a y-parallel axis at height -R
            u, w = p[:, 0], p[:, 2]
            th = u / R
            rho = R + w
            out[:, 0] = rho * np.sin(th)
            out[:, 2] = rho * np.cos(th) - R
            J[:, 0, 0] = rho / R * np.cos(th)
            J[:, 0, 2] = np.sin(th)
            J[:, 2, 0] = -rho / R * np.sin(th)
            J[:, 2, 2] = np.cos(th)
        return out, J

    def __call__(self, x):
        p = (np.asarray(x) - self.c) * self.S
        out, _ = self._bend(p)
        return out + self.c

    def jacobian(self, x):
        p = (np.asarray(x) - self.c) * self.S
        _, J = self._bend(p)
        return J * self.S[None, None, :]


def make_warps(obj: str, c: np.ndarray):
    if obj == "rope":
        s160, s200 = 160 / 130, 200 / 130
        return [
            Warp("scale_160cm", c, np.array([s160, s160, 1.0])),
            Warp("scale_200cm", c, np.array([s200, s200, 1.0])),
            Warp("bend", c, np.ones(3), "arc", 0.6),
            Warp("bend_scale_160cm", c, np.array([s160, s160, 1.0]), "arc", 0.6),
        ]
    return [
        Warp("scale_76x45", c, np.array([76 / 68, 45 / 42, 1.0])),
        Warp("scale_90x42", c, np.array([90 / 68, 1.0, 1.0])),
        Warp("bend", c, np.ones(3), "drape", 0.4),
        Warp("bend_scale_76x45", c, np.array([76 / 68, 45 / 42, 1.0]), "drape", 0.4),
    ]


# ------------------------------------------------------------------- cases
@dataclass
class Case:
    name: str
    obj: str
    variant: str
    src: np.ndarray
    tgt: np.ndarray
    warp: Warp
    surf_fn: object  # maps f(x) (k,3) -> distance to the true deformed object (k,)
    queries: np.ndarray
    q_tan: np.ndarray
    q_nor: np.ndarray


def _surface_distance_fn(obj, shape, warp):
    """Distance to phi(object): dense nearest neighbour then Gauss-Newton refinement."""
    if obj == "rope":
        u = np.linspace(-0.02, 1.02, 40001)
        dense = warp(shape.point(u))
        tree = cKDTree(dense)

        def fn(p):
            _, idx = tree.query(p)
            uu = u[idx].copy()
            for _ in range(6):
                h = 1e-6
                q = warp(shape.point(uu))
                dq = (warp(shape.point(uu + h)) - warp(shape.point(uu - h))) / (2 * h)
                r = q - p
                uu -= np.sum(r * dq, 1) / np.maximum(np.sum(dq * dq, 1), 1e-300)
            return np.linalg.norm(warp(shape.point(uu)) - p, axis=1)

        return fn
    gu, gv = np.meshgrid(np.linspace(-0.37, 0.37, 300), np.linspace(-0.23, 0.23, 190))
    uv0 = np.c_[gu.ravel(), gv.ravel()]
    tree = cKDTree(warp(shape.point(uv0)))

    def fn(p):
        _, idx = tree.query(p)
        uv = uv0[idx].copy()
        h = 1e-6
        for _ in range(6):
            q = warp(shape.point(uv))
            du = (warp(shape.point(uv + [h, 0])) - warp(shape.point(uv - [h, 0]))) / (2 * h)
            dv = (warp(shape.point(uv + [0, h])) - warp(shape.point(uv - [0, h]))) / (2 * h)
            r = q - p
            Jm = np.stack([du, dv], axis=2)  # (k,3,2)
            JtJ = np.einsum("kai,kaj->kij", Jm, Jm)
            Jtr = np.einsum("kai,ka->ki", Jm, r)
            uv -= np.linalg.solve(JtJ + 1e-18 * np.eye(2), Jtr[..., None])[..., 0]
        return np.linalg.norm(warp(shape.point(uv)) - p, axis=1)

    return fn


def _outliers(rng, pts, k):
    lo = pts.min(0) - [0.1, 0.1, 0.0]
    hi = pts.max(0) + [0.1, 0.1, 0.1]
    return rng.uniform(lo, hi, (k, 3))


VARIANTS = ("clean", "noise2mm", "outliers20", "resampled", "combined")


def make_cases(variants=VARIANTS):
    cases = []
    for oi, obj in enumerate(("rope", "towel")):
        rng_obj = np.random.default_rng(SEED + 1000 * oi)
        if obj == "rope":
            shape = Rope()
            us = shape.sample(200)
            src = shape.point(us)
            uq = np.array([0.1, 0.3, 0.5, 0.7, 0.9, 0.25, 0.6])
            q = shape.point(uq)
            q[5:, 2] += 0.05
            q_tan, q_nor = shape.tangent(uq), shape.normal(uq)
            resamp = shape.point(shape.sample(260, offset=0.37))
        else:
            shape = Towel(rng_obj)
            src = shape.point(shape.grid())
            uvq = np.array(
                [[-0.25, -0.1], [-0.1, 0.12], [0.0, 0.0], [0.15, -0.05], [0.27, 0.15], [-0.15, 0.05], [0.2, -0.1]]
            )
            q = shape.point(uvq)
            q[5:, 2] += 0.05
            q_tan, q_nor = shape.tangent(uvq), shape.normal(uvq)
            ruv = np.c_[
                rng_obj.uniform(-TOWEL_W / 2, TOWEL_W / 2, 520), rng_obj.uniform(-TOWEL_H / 2, TOWEL_H / 2, 520)
            ]
            resamp = shape.point(ruv)
        c = src.mean(0)
        for wi, warp in enumerate(make_warps(obj, c)):
            surf = _surface_distance_fn(obj, shape, warp)
            for var in variants:
                vi = VARIANTS.index(var)  # seeds do not depend on which variants are run
                rng = np.random.default_rng(SEED + 1000 * oi + 100 * wi + vi)
                base = warp(resamp) if var in ("resampled", "combined") else warp(src)
                tgt = base.copy()
                if var in ("noise2mm", "combined"):
                    tgt = tgt + rng.normal(0, 0.002, tgt.shape)
                if var in ("outliers20", "combined"):
                    k = int(round(len(tgt) / 4))  # 20 % of the final target
                    tgt = np.vstack([tgt, _outliers(rng, base, k)])
                tgt = tgt[rng.permutation(len(tgt))]
                cases.append(Case(f"{obj}__{warp.name}__{var}", obj, var, src, tgt, warp, surf, q, q_tan, q_nor))
    return cases


# ------------------------------------------------------------------ metrics
def _angle_deg(a, b):
    c = np.sum(a * b, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _force_angles(Je, Jt, normals):
    """Force-direction errors (deg): J_est v vs J_true v for v = the object normal, and the mean
    over v = e_x, e_y, e_z (the reference runs' "force dir err")."""
    nor = _angle_deg(np.einsum("mga,ma->mg", Je, normals), np.einsum("mga,ma->mg", Jt, normals))
    axes = [_angle_deg(Je @ e, Jt @ e) for e in np.eye(3)]
    return {"force_nor_deg": float(nor.mean()), "force_axes_deg": float(np.mean(axes))}


def evaluate(case: Case, kwargs, repeat: int):
    times, cpu = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        c0 = time.process_time()
        res = tps_rpm(case.src, case.tgt, **kwargs)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    f = res.forward
    fx = f(case.src)
    err = np.linalg.norm(fx - case.warp(case.src), axis=1)
    surf = case.surf_fn(fx)
    Je = f.jacobian(case.queries)
    Jt = case.warp.jacobian(case.queries)

    def rel(v):
        a = np.einsum("mga,ma->mg", Je, v)
        b = np.einsum("mga,ma->mg", Jt, v)
        return float(np.mean(np.linalg.norm(a - b, axis=1) / np.linalg.norm(b, axis=1)))

    frob = float(np.mean(np.linalg.norm(Je - Jt, axis=(1, 2)) / np.linalg.norm(Jt, axis=(1, 2))))
    return dict(
        case=case.name,
        obj=case.obj,
        variant=case.variant,
        **_force_angles(Je, Jt, case.q_nor),
        err_mean_mm=1e3 * float(err.mean()),
        err_max_mm=1e3 * float(err.max()),
        surf_mm=1e3 * float(surf.mean()),
        J_frob=frob,
        J_tan=rel(case.q_tan),
        J_nor=rel(case.q_nor),
        time_s=float(np.median(times)),
        cpu_s=float(np.median(cpu)),
        cost=res.cost,
    )


GOALS_ISSUE4 = [  # (object, variant, metric, limit, time limit (s) or None, description); kept for comparison
    ("rope", "clean", "err_mean_mm", 1.3, 0.16, "rope clean <= 1.3 mm, <= 0.16 s"),
    ("towel", "clean", "err_mean_mm", 0.10, 0.85, "towel clean <= 0.10 mm, <= 0.85 s"),
    ("rope", "outliers20", "err_mean_mm", 5.0, None, "rope 20% outliers <= 5 mm"),
    ("towel", "outliers20", "err_mean_mm", 2.0, None, "towel 20% outliers <= 2 mm"),
    ("rope", "resampled", "surf_mm", 0.2, None, "rope resampled surface distance <= 0.2 mm"),
    ("towel", "resampled", "surf_mm", 0.2, None, "towel resampled surface distance <= 0.2 mm"),
]
# issue 19: every group within 5 % of the reference's err_mean, the outlier groups >= 3x better,
# time <= 1.2x the reference's single-thread time (median of 5 calls, this 2-vCPU machine type)
# on the four bend cases below
ERR_TOL = 1.05
OUTLIER_FACTOR = 3.0
TIME_TOL = 1.2
REFERENCE_TIME = {
    "rope__bend__clean": 0.16,
    "rope__bend__combined": 0.29,
    "towel__bend__clean": 0.85,
    "towel__bend__combined": 1.90,
}  # reference runtimes, RJ-bij (s)
REFERENCE = {  # Berkeley reference (RJ-bij = rapprentice's tps_rpm_bij, library defaults), mean of
    # the 4 warps per object/variant: err_mean (surf) mm
    ("rope", "clean"): (1.34, 0.14),
    ("rope", "noise2mm"): (2.68, 1.48),
    ("rope", "outliers20"): (21.14, 6.05),
    ("rope", "resampled"): (4.36, 0.13),
    ("rope", "combined"): (16.08, 2.19),
    ("towel", "clean"): (0.10, 0.04),
    ("towel", "noise2mm"): (3.01, 1.55),
    ("towel", "outliers20"): (5.67, 3.78),
    ("towel", "resampled"): (27.50, 0.22),
    ("towel", "combined"): (26.85, 3.72),
}


def _group_means(rows):
    groups = {}
    for r in rows:
        groups.setdefault((r["obj"], r["variant"]), []).append(r)
    return groups


def resampled_explanation(cases, rows):
    """Measured facts behind the randomly resampled towel's error (printed, not judged).

    The error is measured at the source grid points against phi(x_i), but the
    target is a different, random sample of the same surface: TPS-RPM's
    softassign transports mass, so f follows the target sample's centroid and
    spread, which differ from the grid's by sampling alone.
    """
    print(
        "\nWhy the randomly resampled towel stays above 10 mm (error at the source points, "
        "target = 520 random (u, v) samples, not the grid):"
    )
    print(
        f"  {'case':36s} {'err':>6s} {'surf':>6s} {'sample centroid off':>19s} {'sample spread':>13s} {'f spread':>8s}"
    )
    by_name = {r["case"]: r for r in rows}
    for c in cases:
        if c.obj != "towel" or c.variant != "resampled" or c.name not in by_name:
            continue
        true = c.warp(c.src)
        # target sample vs phi(grid): in-plane centroid offset (mm) and spread ratio (geometric mean of x, y)
        off = 1e3 * np.linalg.norm(c.tgt[:, :2].mean(0) - true[:, :2].mean(0))
        spread = float(np.sqrt(np.prod(c.tgt[:, :2].std(0) / true[:, :2].std(0))))
        fx = tps_rpm(c.src, c.tgt).forward(c.src)
        fspread = float(np.sqrt(np.prod(fx[:, :2].std(0) / true[:, :2].std(0))))
        r = by_name[c.name]
        print(
            f"  {c.name:36s} {r['err_mean_mm']:6.2f} {r['surf_mm']:6.3f} {off:16.1f} mm {spread:13.3f} {fspread:8.3f}"
        )
    print(
        "  f(x_i) lies on the true surface (surf, mm) but slides along it: the random sample's centroid is\n"
        "  several mm off and its spread ~7 % narrower than the grid's (a 25-point grid spans its edges,\n"
        "  a uniform sample's spread is 24/25 of that, plus sampling noise), and the mass-transporting\n"
        "  softassign makes f follow the sample (f spread ~ sample spread).  The reference shows the same\n"
        "  (27.5 mm, surf 0.22 mm).  Regular re-grids of 0.5x and 2x the points are registered to a few mm\n"
        "  (table 'resampled grids' below and tests/test_registration_resampling.py)."
    )


def resampled_grid_cases():
    """(object, warp name, source, target, warp, surface-distance fn): regular resamplings at 0.5x and 2x."""
    out = []
    rope = Rope()
    src = rope.point(rope.sample(200))
    for w in make_warps("rope", src.mean(0)):
        surf = _surface_distance_fn("rope", rope, w)
        for m in (100, 400):
            out.append(("rope", w.name, src, w(rope.point(rope.sample(m, offset=0.37))), w, surf))
    towel = Towel(np.random.default_rng(SEED + 1000))
    src = towel.point(towel.grid())
    for w in make_warps("towel", src.mean(0)):
        surf = _surface_distance_fn("towel", towel, w)
        for nu, nv in ((18, 11), (35, 23)):
            out.append(("towel", w.name, src, w(towel.point(towel.grid(nu, nv))), w, surf))
    return out


def _grid_errors(grid_cases, kwargs):
    rows = []
    for obj, wn, src, tgt, w, surf in grid_cases:
        try:
            fx = tps_rpm(src, tgt, **kwargs).forward(src)
            rows.append((obj, wn, len(tgt), 1e3 * np.linalg.norm(fx - w(src), axis=1).mean(), 1e3 * surf(fx).mean()))
        except Exception:  # noqa: BLE001 - a failed registration is a result here
            rows.append((obj, wn, len(tgt), float("nan"), float("nan")))
    return rows


def resampled_grid_table(kwargs, grid_cases):
    """Rope and towel registered to regular resamplings of 0.5x and 2x the source's points."""
    print("\nResampled grids (target = the same object resampled regularly at another point count):")
    print(f"  {'object/warp':28s} {'m':>4s} {'err mean':>8s} {'surf':>7s}")
    out = _grid_errors(grid_cases, kwargs)
    for obj, wn, m, e, sd in out:
        print(f"  {obj + '/' + wn:28s} {m:4d} {e:8.3f} {sd:7.3f}")
    return out


ABLATIONS = [  # (label, tps_rpm overrides): each changes one thing against the defaults
    ("defaults (preset 'default', the studies')", {}),
    ("preset 'accurate' (rot_reg 1e-3, reg_final 3e-3)", {"preset": "accurate"}),
    ("rot_reg 1e-3 on every axis", {"rot_reg": 1e-3}),
    ("reg_final 3e-3", {"reg_final": 3e-3}),
    ("density prior ratio 1.5, power 4 (issue 4)", {"density_ratio": 1.5, "density_power": 4}),
    ("no density prior", {"density_prior": False}),
    ("no count balance (issue 4)", {"balance_counts": False}),
    ("no rad_floor (issue 4)", {"rad_floor": 0.0}),
    ("rapprentice schedule (20 levels, r 5 mm, no polish)", {"n_iter": 20, "polish_iter": 0, "rad_final": 0.005}),
    ("longer schedule (45 levels, 10 polish)", {"n_iter": 45, "polish_iter": 10}),
    ("3 Sinkhorn sweeps (not 10)", {"n_sinkhorn": 3}),
    ("outlier prior 0.05 (not 0.1)", {"outlier_prior": 0.05}),
    ("forward only (not bidirectional)", {"bidirectional": False}),
    ("all issue-4 defaults", {"density_ratio": 1.5, "density_power": 4, "balance_counts": False, "rad_floor": 0.0}),
]


def ablation(cases, grid_cases):
    """Group-mean err_mean (mm) for the defaults and one change put back at a time (one call per case).

    The last two columns are the means over the regular 0.5x / 2x resamplings
    (``resampled_grid_cases``; worst case in brackets), which the benchmark's
    own variants do not contain.
    """
    keys = list(dict.fromkeys((c.obj, c.variant) for c in cases))
    print(
        "\nAblation: mean err (mm) per group, one change against the defaults at a time (ref = Berkeley RJ-bij);"
        "\n  r/grids, t/grids: regular resamplings at 0.5x and 2x the points, mean (worst)"
    )
    print(
        f"  {'variant':52s} "
        + " ".join(f"{o[:1]}/{v[:6]:>6s}" for o, v in keys)
        + f" {'r/grids':>13s} {'t/grids':>13s}"
    )
    print(f"  {'reference':52s} " + " ".join(f"{REFERENCE[k][0]:8.2f}" for k in keys))
    table = {}
    for label, over in ABLATIONS:
        g = {}
        for c in cases:
            try:
                fx = tps_rpm(c.src, c.tgt, **over).forward(c.src)
                e = 1e3 * float(np.linalg.norm(fx - c.warp(c.src), axis=1).mean())
            except Exception:  # noqa: BLE001 - a failed registration is a result here
                e = float("nan")
            g.setdefault((c.obj, c.variant), []).append(e)
        table[label] = {k: float(np.mean(v)) for k, v in g.items()}
        gr = _grid_errors(grid_cases, over)
        cols = ""
        for obj in ("rope", "towel"):
            e = np.array([r[3] for r in gr if r[0] == obj])
            table[label][(obj, "grids")] = float(np.mean(e))
            cols += f" {np.mean(e):6.2f} ({np.max(e):5.1f})"
        print(f"  {label:52s} " + " ".join(f"{table[label][k]:8.2f}" for k in keys) + cols, flush=True)
    return table


def _meets_goals(means):
    """Issue-19 accuracy goals on a {(obj, variant): err_mean} dict."""
    ok = True
    for key, e in means.items():
        ref = REFERENCE[key][0]
        ok &= e <= (ref / OUTLIER_FACTOR if key[1] == "outliers20" else ERR_TOL * ref)
    return bool(ok)


def preset_table(cases, rows_default):
    """Every named preset of :data:`lfd.registration.PRESETS` on the same cases (one call per case)."""
    from lfd.registration import PRESETS

    keys = list(dict.fromkeys((c.obj, c.variant) for c in cases))
    print(
        "\nPresets (tps_rpm(preset=...); a study selects one with params.registration.preset): mean err (mm) per group,"
        "\n  force-direction error (deg) along the normal / mean over the axes, worst cpu s, issue-19 accuracy goals"
    )
    print(f"  {'preset':10s} " + " ".join(f"{o[:1]}/{v[:6]:>6s}" for o, v in keys) + "  nor/axes deg  cpu s  goals")
    print(f"  {'reference':10s} " + " ".join(f"{REFERENCE[k][0]:8.2f}" for k in keys) + f"  {'-':>5s}/10.1")
    out = {}
    for name, over in PRESETS.items():
        rows = rows_default if not over else [evaluate(c, {"preset": name}, 1) for c in cases]
        g = _group_means(rows)
        means = {k: float(np.mean([r["err_mean_mm"] for r in g[k]])) for k in keys}
        nor = np.mean([r["force_nor_deg"] for r in rows])
        axes = np.mean([r["force_axes_deg"] for r in rows])
        ok = _meets_goals(means) if len(keys) == len(REFERENCE) else None
        out[name] = dict(means=means, nor=nor, axes=axes, ok=ok)
        print(
            f"  {name:10s} "
            + " ".join(f"{means[k]:8.2f}" for k in keys)
            + f"  {nor:5.1f}/{axes:4.1f}  {max(r['cpu_s'] for r in rows):5.2f}  "
            + ("all met" if ok else "not all" if ok is not None else "-"),
            flush=True,
        )
    print(
        "  The deformable studies use 'default' (no conf/study file sets params.registration).  'accurate' meets\n"
        "  every goal here, but its free vertical row of B shrinks the heights of the simulator's rendered\n"
        "  clouds (B_zz ~0.5 on the rope, ~0 on the towel: --sim-check), which would squash warped gripper\n"
        "  heights, and its final lambda 3e-3 fits the crumpled towel looser; 'default' keeps B_zz ~1 and\n"
        "  transfers forces along the normal closer to the truth (column nor)."
    )
    return out


def sim_check():
    """The presets on the simulator's rendered scene clouds (no ground truth: fit and vertical scale).

    Scene 11's cloud is registered to scenes 12-14 of the rope, towel (2 cm voxels,
    as conf/study/towel_flatten.yaml) and whiteboard; printed per preset: the mean
    distance of f(source) to the target and back (mm) and ``B_zz``, the vertical
    scale of the warp's linear part (the true scenes differ in placement and shape
    on the table, not in height, so ``B_zz`` should stay near 1).
    """
    from lfd.registration import PRESETS
    from lfd.registration.pointcloud import voxel_downsample
    from lfd.sim.deformable import scene_cloud

    print("\nSimulator scene clouds (scene 11 -> 12, 13, 14): fit f(src)->tgt / tgt->f(src) mm, B_zz")
    for task, vox in (("rope", None), ("towel", 0.02), ("whiteboard", None)):
        clouds = [scene_cloud(task, {}, s) for s in (11, 12, 13, 14)]
        if vox:
            clouds = [voxel_downsample(c, vox) for c in clouds]
        configs = [(name, {"preset": name}) for name in PRESETS] + [("default, reg_final 3e-3", {"reg_final": 3e-3})]
        for name, kw in configs:
            out = []
            for tgt in clouds[1:]:
                res = tps_rpm(clouds[0], tgt, **kw)
                fx = res.forward(clouds[0])
                d1 = 1e3 * cKDTree(tgt).query(fx)[0].mean()
                d2 = 1e3 * cKDTree(fx).query(tgt)[0].mean()
                out.append(f"{d1:4.1f}/{d2:4.1f} B_zz {res.forward.lin_[2, 2]:5.2f}")
            print(f"  {task:10s} {name:24s} " + "   ".join(out), flush=True)


def _parse_args(argv):
    """Command-line options of :func:`main` (``argv``: list of str, or ``None`` for ``sys.argv``)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="clean and outliers20 variants only")
    ap.add_argument("--variants", nargs="*", default=None)
    ap.add_argument("--repeat", type=int, default=3, help="calls per case for the median time")
    ap.add_argument("--params", default="{}", help="JSON dict of tps_rpm keyword overrides")
    ap.add_argument("--json", default=None, help="write all rows to this JSON file")
    ap.add_argument(
        "--sim-check",
        action="store_true",
        help="also register the simulator's rendered scene clouds with every preset (needs pybullet)",
    )
    ap.add_argument(
        "--ablation",
        action="store_true",
        help="also print the group means with each issue-19 change put back (where the error comes from)",
    )
    return ap.parse_args(argv)


def _run_cases(cases, kwargs, repeat):
    """Register every case (after one warm-up call) and print its row as it is done.

    Returns the rows of :func:`evaluate` (errors in mm, times in s), in the order of ``cases``.
    """
    tps_rpm(cases[0].src, cases[0].tgt, **kwargs)  # warm-up
    rows = []
    hdr = (
        f"{'case':38s} {'n':>4s} {'m':>4s} {'err mean':>8s} {'err max':>8s} {'surf':>7s} "
        f"{'J frob':>7s} {'J tan':>6s} {'J nor':>6s} {'wall s':>7s} {'cpu s':>6s}"
    )
    print(hdr)
    print("-" * len(hdr))
    for case in cases:
        r = evaluate(case, kwargs, repeat)
        rows.append(r)
        print(
            f"{r['case']:38s} {len(case.src):4d} {len(case.tgt):4d} {r['err_mean_mm']:8.3f} {r['err_max_mm']:8.2f} "
            f"{r['surf_mm']:7.3f} {r['J_frob']:7.3f} {r['J_tan']:6.3f} {r['J_nor']:6.3f} {r['time_s']:7.3f} "
            f"{r['cpu_s']:6.3f}",
            flush=True,
        )
    return rows


def _print_group_means(groups, rows):
    """Print the per-group means against the reference and the Jacobian and force-direction errors."""
    print(
        "\nMean over the 4 warps (mm): ours err_mean (surf) | reference RJ-bij err_mean (surf) | ours/ref | worst cpu s"
    )
    for key, rs in groups.items():
        e = np.mean([r["err_mean_mm"] for r in rs])
        s = np.mean([r["surf_mm"] for r in rs])
        ref = REFERENCE.get(key)
        reft = f"{ref[0]:6.2f} ({ref[1]:.2f}) | {e / ref[0]:5.2f}" if ref else ""
        print(f"  {key[0]:5s} {key[1]:11s} {e:7.3f} ({s:.3f}) | {reft} | {max(r['cpu_s'] for r in rs):.3f}")
    jt = np.mean([r["J_tan"] for r in rows])
    jn = np.mean([r["J_nor"] for r in rows])
    print(f"\nJacobian rel. error over all cases: tangent {jt:.3f}, normal {jn:.3f} (reference RJ-bij: 0.197 / 0.286)")
    print(
        "Force-direction error over all cases: mean over the axes "
        f"{np.mean([r['force_axes_deg'] for r in rows]):.2f} deg "
        f"(reference RJ-bij: 10.1 deg), along the object normal {np.mean([r['force_nor_deg'] for r in rows]):.2f} deg"
    )


def _print_goals(groups, rows, kwargs):
    """Print every accuracy and time goal against the reference, MET or NOT MET, and a verdict."""
    print(
        f"\nGoals (issue 19), {'defaults' if not kwargs else json.dumps(kwargs)}: every group's mean err <= "
        f"{ERR_TOL:g} x the reference's, the 20 % outlier groups "
        f"<= reference / {OUTLIER_FACTOR:g}, cpu time <= {TIME_TOL:g} x the reference's (notes Table D):"
    )
    n_unmet = 0
    for key, rs in groups.items():
        ref = REFERENCE[key][0]
        lim = ref / OUTLIER_FACTOR if key[1] == "outliers20" else ERR_TOL * ref
        val = float(np.mean([r["err_mean_mm"] for r in rs]))
        ok = val <= lim
        n_unmet += not ok
        print(
            f"  [{'MET' if ok else 'NOT MET'}] {key[0]} {key[1]}: err {val:.3f} mm <= {lim:.3f} mm "
            f"(reference {ref:.2f})"
        )
    by_name = {r["case"]: r for r in rows}
    for name, tref in REFERENCE_TIME.items():
        if name not in by_name:
            continue
        t, tw = by_name[name]["cpu_s"], by_name[name]["time_s"]
        ok = t <= TIME_TOL * tref
        n_unmet += not ok
        print(
            f"  [{'MET' if ok else 'NOT MET'}] time {name}: {t:.3f} s cpu ({tw:.3f} s wall) <= "
            f"{TIME_TOL * tref:.3f} s (reference {tref:.2f} s)"
        )
    print(
        "All issue-19 goals met."
        if n_unmet == 0
        else f"{n_unmet} issue-19 goal(s) not met with these parameters (see the preset table above)."
    )


def _print_earlier_goals(groups):
    """Print the goals of :data:`GOALS_ISSUE4`, met or not met (skipped for variants not run)."""
    print("\nEarlier goals (issue 4), for comparison:")
    for obj, var, metric, lim, tlim, desc in GOALS_ISSUE4:
        rs = groups.get((obj, var))
        if not rs:
            print(f"  [skip] {desc} (variant not run)")
            continue
        val = float(np.mean([r[metric] for r in rs]))
        ok = val <= lim
        msg = f"{metric.split('_')[0]} {val:.3f} mm"
        if tlim is not None:
            tb = [r for r in rs if "__bend__" in r["case"]] or rs
            t = tb[0]["cpu_s"]
            msg += f", bend-case time {t:.3f} s cpu"
            ok = ok and t <= tlim
        print(f"  [{'met' if ok else 'not met'}] {desc}: {msg}")


def _print_extra_tables(args, kwargs, cases, rows, groups):
    """Print the tables the options ask for: resampled towel, resampled grids, simulator clouds, ablation."""
    if ("towel", "resampled") in groups and not kwargs:
        resampled_explanation(cases, rows)
    grid_cases = resampled_grid_cases()
    if not args.quick and args.variants is None:
        resampled_grid_table(kwargs, grid_cases)
    if args.sim_check:
        sim_check()
    if args.ablation:
        ablation(cases, grid_cases)


def main(argv=None):
    """Run the benchmark: parse ``argv``, register every case, print the tables; return the rows."""
    args = _parse_args(argv)
    variants = args.variants or (
        ("clean", "outliers20") if args.quick else ("clean", "noise2mm", "outliers20", "resampled", "combined")
    )
    kwargs = json.loads(args.params)
    cases = make_cases(variants)
    rows = _run_cases(cases, kwargs, args.repeat)
    groups = _group_means(rows)
    _print_group_means(groups, rows)
    if not kwargs and args.variants is None and not args.quick:
        preset_table(cases, rows)
    _print_goals(groups, rows, kwargs)
    _print_earlier_goals(groups)
    _print_extra_tables(args, kwargs, cases, rows, groups)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return rows


if __name__ == "__main__":
    main()
