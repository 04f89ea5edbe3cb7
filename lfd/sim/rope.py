"""Rope world: a capsule chain on a table with a loose overhand knot, tightened by pulling both ends.

How the solver setting was found (the measurements of cheaper settings): ``docs/worlds.md``,
*Rope: how its choices were found*.

Model (after bulletsim's ``CapsuleRope``, the rope Lee et al. used;
PyBullet's constraint and multibody documentation)
----------------------------------------------------------------------------
A 1 cm rope (radius 5 mm, Lee et al.'s ``ROPE_RADIUS``) as a chain of rigid
capsules, one per ``segment_m`` = 2 cm, joined at their tips:

* **Stretch.** Consecutive segments are joined by ``JOINT_POINT2POINT``
  constraints at their tips with ``joint_max_force_N`` = 10 kN (a 10 mm
  nylon rope breaks at about 20 kN; the cap only has to exceed every force
  the robot can apply, :data:`lfd.sim.robot.PANDA_MAX_FORCE_N` = 50 N per
  arm). PyBullet solves the joints iteratively (sequential impulses), so a
  long chain under tension stretches numerically; the error shrinks with the
  square of the step, so the world takes ``substeps`` = 4 solver sub-steps of
  0.25 ms per 1 ms step, each with ``solver_iterations`` = 20, the cheapest
  setting that keeps the stretch in bound: a pull of 150 N stretches the rope
  by about 4 % (``benchmarks/world_cost.py``; ``tests/test_rope_physics.py``
  pulls with 150 N and requires < 5 % and no open joint). A real nylon rope
  (EA ~ 10 kN) would stretch 1.5 % at 150 N, a pull 3.5x the grip limit; the
  residual stretch is of the physical order.
* **Bending and torsion.** The joints are free (no elastic bending or
  torsion): a soft 1 cm cotton/nylon rope has a bending length
  ``(EI / (rho g))^(1/3)`` of a few cm (EI ~ 1e-5 N m^2, rho g ~ 0.6 N/m),
  about one or two segments, so the chain's 2 cm resolution is the
  bending stiffness it can show. Collisions between segments ``i`` and
  ``i+1``, ``i+2`` are disabled (bent joints would fight the constraint).
* Line density ``line_density_kg_m`` = 0.2 kg/m (4 g per segment; a 10 mm
  braided rope weighs 0.06-0.08 kg/m, the heavier chain keeps the segment
  to grasp mass ratio workable for the solver), lateral friction 0.5,
  linear/angular damping 0.4 (1/s, PyBullet's velocity damping), all bodies
  multibodies (``useMaximalCoordinates=False``) so constraint forces can be
  read back.
* ``dt_s`` = 1 ms.
* The robot (:mod:`lfd.sim.robot`): two floating hands with the Panda's
  Cartesian inertia (``gripper_mass_kg`` 6.5 kg), its force limit
  (``max_force_N`` 50 N, a stall beyond) and the Franka Hand's grip limit
  (``grip_force_limit_N`` 42 N): each hand holds the rope by a p2p
  constraint at the end segment's outer tip that transmits at most the grip
  limit; pulled harder, the rope slips out of the fingers (recorded as
  ``slipped``, never as a failure).
* ``mode="panda"`` (the studies' default, ``conf/task/rope.yaml``): two
  Franka Pandas grasping at the fingertips by the same force-limited p2p
  constraint, parked once from the rope's cloud where the hands reach from
  the rope ends out to the span of a tight knot along the tails
  (:meth:`RopeWorld.panda_bases`; the paper's PR2 drives its base to the
  task). The teacher drives
  them by Cartesian impedance through joint torques
  (:class:`lfd.sim.robot.PandaTaskSpace`, a person teleoperating the arms);
  learned plans are executed in joint space (paper 001, Sec. VI-D,
  :mod:`lfd.sim.joint_execution`). Forces are recorded from the joint
  torques with the arms' own dynamics taken out
  (:meth:`lfd.sim.robot.PandaArms.ee_wrench`).
* ``mode="floating"``: the two floating hands described above.
* Divergence (a bug in the world, never a result): a joint gap larger than
  ``(max_stretch_ratio - 1) * segment_m`` (ratio 1.2), NaN, or a body faster
  than 10 m/s raises :class:`~lfd.sim.pybullet_util.SimulationDiverged`.

Physical range (:data:`ROPE_RANGES`): rope length 1.0-3.0 m (the knot and
the curves feeding it take about 1 m; at 3 m the drawn-out knot spans 0.85
m, inside the camera's 1.15 m), segment
1-5 cm; other values are refused at once, naming the key.

Initial state
-------------
The state after the paper's first two knot-tying stages: a loose overhand knot
lying on the table. It is built as an open trefoil (the trefoil knot
``(sin t + 2 sin 2t, cos t - 2 cos 2t, -sin 3t)`` cut open at one outer lobe)
scaled by ``knot_scale_m`` (loop size), with crossing heights of
``knot_height_m``, whose two tails leave the knot side by side and then run
straight along +x / -x. The seed jitters the knot scale, the tails' bend, the
placement (position and yaw) and adds a smooth in-plane wobble; the rope is
then dropped and settles for ``settle_s``.

Test ropes longer than the demonstration rope keep its layout of
the ends (``layout_length_m`` = 1.3 m, the demo length of paper 001's Table
I): the ends lie where they lie on the 1.3 m rope, with the same straight
tails and end-to-end distance, and the extra length is in the knot, whose
loop and the curved stretches feeding it are drawn out across the tails'
direction (:func:`overhand_knot_curve`). Tightening a longer rope then needs
the arms to pull that length out of the loop, i.e. to move further apart,
which is the situation of the paper ("the arms must move further apart for
longer ropes"); a kinematic replay of the warped demos stops short of it.
The footprint along the tails stays that of the demo rope, so the camera
(1 m above the rope's centre, 60 degrees vertical field of view: 1.5 x 1.15
m on the table) sees the whole rope at every length of the studies, 1.2-2.5 m
(``tests/test_paper_scenes.py``). Shorter ropes have shorter straight tails.

Metrics (:func:`rope_metrics`, independent of the controller)
-------------------------------------------------------------
* ``loop_diameter_m``: top-down crossings of the rope centre-line are found;
  the loop is the stretch of rope between the first and last crossing of the
  knot; a least-squares circle fit of its nodes gives a centre-line diameter
  ``D``. The knot's crossings (:func:`knot_crossings`) are the trefoil of an
  overhand knot, three crossings whose rope intervals pairwise interleave, on
  the shortest stretch; a tail that curls over itself or is laid across the
  other tail adds a crossing that is not the knot's (a dragged rope does, far
  from its knot). Without such a triple every crossing counts.
  The reported loop diameter is ``max(0, D - 2 d)`` with ``d`` the rope
  diameter: a loop closed on the strand that passes through it has a
  centre-line diameter of ``2 d``, so a fully tight knot reports 0 (Table I).
  A rope without crossings (knot lost) reports ``inf`` and ``knotted = 0``.
* ``tension_N``: magnitude of the grasp-constraint forces averaged over both
  grippers and the last 0.1 s.
* ``end_distance_m``: distance between the rope ends.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pybullet as p

from lfd.control.plan import ControllerPlan
from lfd.sim.errors import SimulationDiverged
from lfd.sim.params import (
    ROPE_DEFAULTS,
    ROPE_RANGES,
    ROPE_TEACHER_DEFAULTS,
    ROPE_TEACHER_RANGES,
    check_ranges,
    critical_damping,
)
from lfd.sim.pybullet_util import Camera, connect, min_jerk, render_cloud, smooth_noise
from lfd.sim.robot import FloatingGrippers
from lfd.sim.world import World, demo_schema

log = logging.getLogger(__name__)

__all__ = [
    "ROPE_DEFAULTS",
    "ROPE_TEACHER_DEFAULTS",
    "RopeWorld",
    "overhand_knot_curve",
    "resample_polyline",
    "chord_resample",
    "crossings_xy",
    "circle_fit",
    "knot_crossings",
    "loop_diameter",
    "rope_metrics",
    "rope_teacher_plan",
    "ROPE_SCHEMA",
    "ROPE_RANGES",
    "ROPE_TEACHER_RANGES",
]

ROPE_SCHEMA = demo_schema("rope", "(rope only)")


def resample_polyline(pts: np.ndarray, spacing: float) -> np.ndarray:
    """Resample a polyline (n,3) at (nearly) constant arc-length ``spacing``."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    n = max(1, int(round(s[-1] / spacing)))
    q = np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(q, s, pts[:, k]) for k in range(pts.shape[1])], 1)


def chord_resample(pts: np.ndarray, chord: float) -> np.ndarray:
    """Nodes along a polyline (n,3) whose consecutive Euclidean distances all equal ``chord``.

    Arc-length resampling (:func:`resample_polyline`) cuts corners: across a
    sharp bend two nodes end up closer than a segment length, and a chain of
    rigid capsules built on them starts with open joints (the solver then
    snaps them shut violently). Walking the polyline and placing each node at
    exactly ``chord`` from the previous one avoids that; the last node lies
    within ``chord`` of the polyline's end.
    """
    pts = np.asarray(pts, float)
    out = [pts[0]]
    cur = pts[0]
    i, u0 = 0, 0.0  # position on the polyline: segment pts[i] -> pts[i+1], parameter u0
    while i < len(pts) - 1:
        a, b = pts[i], pts[i + 1]
        d = b - a
        A = float(d @ d)
        if A > 0.0 and np.linalg.norm(b - cur) >= chord:
            # |a + u d - cur| = chord has a root in [u0, 1]: take the largest one
            f = a - cur
            B, C = 2.0 * float(f @ d), float(f @ f) - chord * chord
            u = (-B + math.sqrt(max(B * B - 4 * A * C, 0.0))) / (2 * A)
            u0 = min(max(u, u0), 1.0)
            cur = a + u0 * d
            out.append(cur)
        else:
            i, u0 = i + 1, 0.0
    return np.asarray(out)


def _bezier(P0, P1, P2, P3, n=120):
    s = np.linspace(0, 1, n)[:, None]
    return (1 - s) ** 3 * P0 + 3 * (1 - s) ** 2 * s * P1 + 3 * (1 - s) * s**2 * P2 + s**3 * P3


def _knot_polyline(
    a: float, bend: float, drop: float, scale_m: float, height_m: float, scale_y_m: float | None = None
) -> np.ndarray:
    """Knot with its two curved tails (no straight tails), nodes (n, 3).

    ``scale_m`` scales x (and y unless ``scale_y_m`` is given); the tails end
    at ``(+-4.5 scale_m, -drop scale_y_m)`` and leave along +x / -x.
    """
    sy = scale_m if scale_y_m is None else scale_y_m
    t = np.linspace(np.pi + a, 3 * np.pi - a, 600)
    K = np.stack([np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)], 1)
    Ts = K[0] - K[1]
    Ts[2] = 0
    Ts /= np.linalg.norm(Ts)
    Te = K[-1] - K[-2]
    Te[2] = 0
    Te /= np.linalg.norm(Te)
    As = _bezier(K[0], K[0] + bend * Ts, np.array([2.5, -drop, 0]), np.array([4.5, -drop, 0]))
    Ae = _bezier(K[-1], K[-1] + bend * Te, np.array([-2.5, -drop, 0]), np.array([-4.5, -drop, 0]))
    pts = np.vstack([As[::-1][:-1], K, Ae[1:]])
    pts[:, 0] *= scale_m
    pts[:, 1] *= sy
    pts[:, 2] *= height_m
    return pts


def _arc_length(pts: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def overhand_knot_curve(
    length_m: float,
    scale_m: float,
    height_m: float,
    rng: np.random.Generator | None = None,
    segment_m: float = 0.02,
    layout_length_m: float | None = None,
) -> np.ndarray:
    """Centre-line of a loose open overhand knot with straight tails, nodes (N+1, 3).

    The knot is centred near the origin, the tails run along +x (first node)
    and -x (last node) at ``y = -drop * scale_m`` (``drop`` ~ 5); z is relative
    to the rope axis (add the radius to lay it on a table). Resampled at
    ``segment_m``.

    Longer ropes (paper 001, Sec. VII: the arms "must move further apart for
    longer ropes"): with ``layout_length_m`` given, every rope keeps the
    layout of the ends of a ``layout_length_m`` rope with a knot of
    ``scale_m`` (the ends at the same places, the same end-to-end distance and
    straight tails), and its extra length ``length_m - layout_length_m``
    goes into the knot: the loop and the curved stretches that feed it
    (the knot's slack) are stretched across the tails' direction (y) until
    the rope has ``length_m``. Pulling the ends apart must then draw that
    extra length out of the loop before the knot closes: the arms have to
    move further apart than on the demo rope. (The knot cannot grow along the
    tails at a fixed end layout: on a 1.3 m rope the straight tails are
    only ~14 cm long.) A rope shorter than ``layout_length_m``, and any
    rope with ``layout_length_m=None``, keeps the knot at ``scale_m`` and
    has straight tails of whatever length is left.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    a = 0.3 + rng.uniform(-0.05, 0.05)
    bend = 1.2 + rng.uniform(-0.2, 0.2)
    drop = 5.0 + rng.uniform(-0.5, 0.5)

    def knot(sy):
        return _knot_polyline(a, bend, drop, scale_m, height_m, sy)

    # a rope shorter than the layout rope has shorter straight tails (there is less rope to lay out)
    ref_L = length_m if layout_length_m is None or length_m <= layout_length_m else float(layout_length_m)
    pts0 = knot(scale_m)
    ext = (ref_L - _arc_length(pts0)) / 2  # straight tail length, the same on every rope
    if ext < 2 * segment_m:
        raise ValueError(
            f"rope length_m={ref_L} is too short for a knot of knot_scale_m={scale_m} "
            f"(the knot alone needs {_arc_length(pts0):.3f} m); use a longer rope or a smaller knot"
        )
    sy = scale_m
    if abs(length_m - ref_L) > 1e-9:
        # solve arc(knot(sy)) + 2 ext = length_m for the knot's y scale (secant steps, ~1e-7 m)
        f = lambda s: _arc_length(knot(s)) + 2 * ext - length_m  # noqa: E731
        s0, s1 = scale_m, scale_m * length_m / ref_L
        f0, f1 = f(s0), f(s1)
        for _ in range(30):
            if abs(f1) < 1e-7 or f1 == f0:
                break
            s0, s1, f0 = s1, s1 - f1 * (s1 - s0) / (f1 - f0), f1
            f1 = f(s1)
        sy = s1
        if not (0.5 * scale_m <= sy <= 6.0 * scale_m) or abs(f1) > 1e-4:
            raise ValueError(
                f"rope length_m={length_m} with the end layout of a {ref_L} m rope needs a knot "
                f"{sy / scale_m:.2f}x as tall, outside [0.5, 6]: use a length closer to layout_length_m={ref_L} m"
            )
    pts = knot(sy)
    pts[:, 1] += drop * (sy - scale_m)  # the ends stay where the layout rope has them
    pts = np.vstack([pts[0] + [ext, 0, 0], pts, pts[-1] - [ext, 0, 0]])
    return resample_polyline(pts, segment_m)


# ------------------------------------------------------------------------------------------
# metrics (pure numpy)
# ------------------------------------------------------------------------------------------
def crossings_xy(nodes: np.ndarray) -> list[tuple[int, int]]:
    """Index pairs ``(i, j)``, ``i < j - 1``, of segments whose top-down projections cross."""
    P = np.asarray(nodes, float)[:, :2]
    a, b = P[:-1], P[1:]
    n = a.shape[0]
    d = b - a
    # segment i vs j: solve a_i + s d_i = a_j + u d_j
    A = a[:, None, :]
    D = d[:, None, :]
    B = a[None, :, :]
    E = d[None, :, :]
    den = D[..., 0] * E[..., 1] - D[..., 1] * E[..., 0]
    diff = B - A
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (diff[..., 0] * E[..., 1] - diff[..., 1] * E[..., 0]) / den
        u = (diff[..., 0] * D[..., 1] - diff[..., 1] * D[..., 0]) / den
    ok = (np.abs(den) > 1e-15) & (s >= 0) & (s < 1) & (u >= 0) & (u < 1)
    ii, jj = np.nonzero(np.triu(ok, k=2))
    return [(int(i), int(j)) for i, j in zip(ii, jj) if j - i >= 2 and j < n]


def circle_fit(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares (Kasa) circle through points (n,2): ``(centre (2,), radius)``."""
    xy = np.asarray(xy, float)
    A = np.c_[2 * xy, np.ones(len(xy))]
    b = (xy**2).sum(1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    c = sol[:2]
    r = math.sqrt(max(sol[2] + c @ c, 0.0))
    return c, r


def _interleaved(a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether the rope intervals of two crossings interleave (``a0 < b0 < a1 < b1`` or the mirror)."""
    (i, j), (k, m) = sorted([a, b])
    return i < k < j < m


def knot_crossings(nodes: np.ndarray) -> list[tuple[int, int]]:
    """The crossings that make the knot, ``[(i, j), ...]`` (segment indices, as :func:`crossings_xy`).

    An overhand knot seen from above is a trefoil: three crossings whose rope
    intervals ``[i, j]`` pairwise interleave (its Gauss code is ``1 2 3 1 2
    3``). A rope can show more crossings than its knot: a tail curled over
    itself (an interval that no other interleaves, a Reidemeister-I twist) or
    a tail laid across the other. When the crossings contain a pairwise
    interleaved triple, the knot is the one spanning the shortest stretch of
    rope; otherwise (fewer than three crossings, or a projection without a
    trefoil) every crossing counts, as a single loop closed on its strand.
    """
    return _knot_of(crossings_xy(nodes))


def _knot_of(cr: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """:func:`knot_crossings` from the rope's crossings ``cr`` (:func:`crossings_xy`)."""
    if len(cr) <= 3:
        return cr
    best, span = None, math.inf
    for a in range(len(cr)):
        for b in range(a + 1, len(cr)):
            if not _interleaved(cr[a], cr[b]):
                continue
            for c in range(b + 1, len(cr)):
                if _interleaved(cr[a], cr[c]) and _interleaved(cr[b], cr[c]):
                    tri = [cr[a], cr[b], cr[c]]
                    s = max(j for _, j in tri) - min(i for i, _ in tri)
                    if s < span:
                        best, span = tri, s
    return best if best is not None else cr


def loop_diameter(nodes: np.ndarray, rope_radius_m: float) -> tuple[float, int]:
    """Knot loop diameter (m) and number of crossings; see module docstring.

    Parameters
    ----------
    nodes : ndarray, shape (N+1, 3)
        Rope centre-line nodes (m).
    rope_radius_m : float
        Rope radius (m).

    Returns
    -------
    diameter_m : float
        ``max(0, D - 2 d)``, ``D`` the centre-line diameter of a circle fit
        of the rope between the first and last of the knot's crossings
        (:func:`knot_crossings`), ``d`` the rope diameter; ``inf`` when the
        rope has no crossing (no knot).
    n_crossings : int
        Every top-down crossing of the centre-line, the knot's and others.
    """
    cr = crossings_xy(nodes)
    if not cr:
        return math.inf, 0
    kc = _knot_of(cr)  # the crossings found once
    i0 = min(i for i, _ in kc)
    i1 = max(j for _, j in kc) + 1
    loop = np.asarray(nodes, float)[i0 : i1 + 1, :2]
    d = 2 * rope_radius_m
    if loop.shape[0] < 4:
        return 0.0, len(cr)
    _, r = circle_fit(loop)
    return max(0.0, 2 * r - 2 * d), len(cr)


def rope_metrics(nodes: np.ndarray, rope_radius_m: float, tension_N: float = 0.0) -> dict[str, float]:
    """Metrics of a rope state given its node positions (N+1, 3)."""
    dia, n_cr = loop_diameter(nodes, rope_radius_m)
    seg = np.linalg.norm(np.diff(nodes, axis=0), axis=1)
    return {
        "loop_diameter_m": float(dia),
        "n_crossings": float(n_cr),
        "knotted": float(n_cr > 0),
        "tension_N": float(tension_N),
        "end_distance_m": float(np.linalg.norm(nodes[-1] - nodes[0])),
        "length_m": float(seg.sum()),
    }


# ------------------------------------------------------------------------------------------
# world
# ------------------------------------------------------------------------------------------
class RopeWorld(World):
    """A capsule rope with a loose overhand knot on a table and two grippers.

    Parameters
    ----------
    params : dict
        World parameters, merged over :data:`ROPE_DEFAULTS` (unknown keys raise).
    seed : int
        Seeds the knot shape, placement and (in the teacher) the demonstrator.
    build_knot : bool
        If False the rope starts straight along x (for tests and calibration).
    nodes : array_like, shape (N+1, 3), optional
        Initial centre-line in world coordinates (m), used as given (no seeded jitter); None: the
        subclass's :meth:`_initial_nodes`, else the knot (or the straight rope).
    """

    kind = "rope"
    check_every = 20

    defaults = ROPE_DEFAULTS
    ranges = ROPE_RANGES

    def __init__(self, params: dict | None = None, seed: int = 0, build_knot: bool = True, nodes=None):
        from lfd.sim.params import check_params

        self.params = prm = check_params(params, self.defaults, f"{self.kind} world")
        check_ranges(prm, self.ranges, "task.params")
        if prm["mode"] not in ("floating", "panda"):
            raise ValueError(f"rope mode must be 'floating' or 'panda', got {prm['mode']!r}")
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.dt = float(prm["dt_s"])
        self.r = float(prm["radius_m"])
        self.L = float(prm["segment_m"])
        if self.L <= 2 * self.r:
            raise ValueError(f"segment_m={self.L} must exceed the capsule diameter 2*radius_m={2 * self.r}")
        self.cid = connect(self.dt, prm["solver_iterations"], substeps=int(prm["substeps"]))
        cid = self.cid
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
        self.table = p.createMultiBody(0, plane, -1, [0, 0, 0], physicsClientId=cid)
        p.changeDynamics(self.table, -1, lateralFriction=prm["friction"], physicsClientId=cid)
        self._build_static()
        if nodes is None:
            nodes = self._initial_nodes()
        if nodes is None:
            if build_knot:
                nodes = overhand_knot_curve(
                    prm["length_m"],
                    prm["knot_scale_m"] * self.rng.uniform(0.9, 1.1),
                    prm["knot_height_m"],
                    self.rng,
                    self.L,
                    layout_length_m=prm["layout_length_m"],
                )
                wob = smooth_noise(self.rng, np.linspace(0, 1, len(nodes)), 2, 0.003, max_freq_hz=2.0)
                nodes[:, :2] += wob
                yaw = self.rng.uniform(-0.15, 0.15)
                off = np.r_[self.rng.uniform(-0.03, 0.03, 2), 0.0]
            else:
                n = max(1, int(round(prm["length_m"] / self.L)))
                nodes = np.c_[np.linspace(prm["length_m"] / 2, -prm["length_m"] / 2, n + 1), np.zeros((n + 1, 2))]
                yaw, off = 0.0, np.zeros(3)
            c, s = math.cos(yaw), math.sin(yaw)
            Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
            nodes = nodes @ Rz.T + off
            nodes[:, 2] += self.r - nodes[:, 2].min() + 0.001
        self._build_chain(np.asarray(nodes, float))
        ends = self.nodes()[[0, -1]]
        start = ends + np.array([0, 0, 0.08])
        if prm["mode"] == "panda":
            from lfd.sim.robot import PandaTaskSpace

            bases, yaws, self.panda_placement = self.panda_bases(start)  # parked for the rope it sees
            self.robot = PandaTaskSpace(cid, bases, yaws, start, self.dt)
            self.robot.arms.grip_limit = float(prm["grip_force_limit_N"])
        else:
            self.robot = FloatingGrippers(
                cid,
                start,
                self.dt,
                mass_kg=prm["gripper_mass_kg"],
                collide=False,
                max_force_N=prm["max_force_N"],
                grip_force_limit_N=prm["grip_force_limit_N"],
            )
        self._tension: list[float] = []
        if prm["settle_s"] > 0:
            self.settle(prm["settle_s"])

    # -- parking -------------------------------------------------------------------------
    #: Cloud points within this distance (m) of a rope end are its tail, whose direction is the pull's.
    TAIL_WINDOW_M = 0.06

    def panda_bases(self, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """Where the two Pandas park: bases from which the hands reach from the rope ends out to a tight knot.

        The paper's robot is a PR2, a mobile two-arm robot that drives its base to the task. Its arms
        (``pr2_description``, PR2/pr2_common) reach 1.00 m from the shoulder-pan axis to the gripper's
        tool frame (0.1 m shoulder offset, 0.4 m upper arm, 0.321 m forearm, 0.18 m wrist to tool
        frame), with the shoulders 0.376 m apart: about 2.4 m between the hands with the arms
        stretched sideways. One Franka Panda reaches 855 mm (Franka Emika datasheet, "maximum
        reach"); its fingertips, pointing down at table height, reach the annulus
        :data:`lfd.sim.params.PANDA_DOWN_REACH_M` = 0.27-0.80 m about the base (measured). Two
        Pandas parked at fixed offsets from the rope ends cannot reach the span a tight 2 m knot needs,
        so the robot parks like the PR2 would, from what it sees, once, before any plan: the
        placement is the same whatever the method and is computed the same way for the demonstration
        and the test scenes.

        From the rendered cloud of the rope (every pixel; :meth:`camera`):

        * **the ends** ``E_k``: the cloud's extreme points along the robot's lateral axis x (the rope
          lies across the robot's front), arm ``k`` taking the end under its start pose ``start[k]``;
        * **the pull direction** ``o_k``: from the centroid of the cloud within
          :attr:`TAIL_WINDOW_M` (6 cm) of ``E_k`` to ``E_k`` (the straight tail), in the table plane;
        * **the rope's length** ``L``: the silhouette's area over the rope's diameter ``2 r``, each
          pixel counted with its footprint ``((z_cam - z) 2 tan(fov/2) / H)^2`` on the horizontal
          plane through its point (a pinhole looking straight down). On the studies' knotted scenes
          (1.2-2.5 m, seeds 0-2) this reads 0.89-0.96 of the true length (the tessellated capsules'
          silhouette is narrower than 1 cm and the crossings hide rope), on a straight rope along x
          1.13 (pixel aliasing of a 2-pixel strip);
        * **the tight knot's span** ``S = L - c 2 r``: the knot takes up
          ``c`` = :data:`lfd.sim.params.ROPE_TIGHT_KNOT_TAKEUP_DIAMETERS` rope diameters (13.4 d =
          13.4 cm, the least measured) and the tails run straight, so each hand travels
          ``s = max(0, (S - |E_1 - E_0|) / 2)`` along ``o_k``.

        Each base stands on the perpendicular bisector of its hand's path ``[E_k, E_k + s o_k]``, on
        the robot's side (-y), at the distance ``h`` from the path that centres the path in the
        annulus ``[r_in, r_out]``: its nearest point (the middle, at ``h``) and its farthest (the ends,
        at ``sqrt(s^2/4 + h^2)``) get the same margin ``m = h - r_in = r_out - sqrt(s^2/4 + h^2)``,
        i.e. ``h = (A^2 - s^2/4) / (2 A)`` with ``A = r_in + r_out``; the base faces the path's middle.
        ``m`` is 0.26 m on the 1.3 m rope and 0.18 m on the 2.5 m one, which covers the length
        estimate's error (an 11 % short reading of a 2.5 m rope leaves the true span 0.11 m inside
        the rim); on a tight 2.0 m knot the IK reaches the span along the tails within 1 cm
        (``tests/test_rope_reach.py``; per length and seed: ``benchmarks/rope_reach.py``).

        Parameters
        ----------
        start : ndarray, shape (2, 3)
            The hands' start positions, m (above the rope ends).

        Returns
        -------
        bases : ndarray, shape (2, 3)
            Base positions on the table plane, m.
        yaws : ndarray, shape (2,)
            Base yaws, rad (pi/2: facing +y).
        info : dict
            ``rope_length_est_m``, ``tight_span_est_m``, ``hand_travel_m`` (``s``), ``setback_m``
            (``h``), ``reach_margin_m`` (``m``), ``ends_m`` (2, 3) and ``pull_dirs`` (2, 3) as seen.

        Raises
        ------
        ValueError
            If no placement keeps the path inside the annulus (a rope too long for two parked
            Pandas' reach).
        """
        from lfd.sim.params import PANDA_DOWN_REACH_M

        cam = self.camera()
        pts = render_cloud(self.cid, cam, self.segments, voxel_m=None)
        ends = self._ends_under_starts(pts[[int(np.argmax(pts[:, 0])), int(np.argmin(pts[:, 0]))]], start)
        o = self._pull_dirs(pts, ends)
        length, span, s = self._tight_knot_travel(pts, cam, ends)
        h, margin = self._setback(s)
        if margin <= 0.0:
            r_in, r_out = PANDA_DOWN_REACH_M
            raise ValueError(
                f"the {self.params['length_m']} m rope (seen as {length:.2f} m) needs the hands {span:.2f} m apart for "
                f"a tight knot, {s:.2f} m of travel per hand: beyond two parked Pandas' reach "
                f"({r_in}-{r_out} m about each base); use a shorter rope (length_m) or mode: floating"
            )
        bases, yaws = self._bases_beside(ends, o, s, h, np.array([[0.0, -1.0], [0.0, -1.0]]))  # the robot's side
        info = {
            "rope_length_est_m": length,
            "tight_span_est_m": span,
            "hand_travel_m": s,
            "setback_m": h,
            "reach_margin_m": margin,
            "ends_m": ends,
            "pull_dirs": o,
        }
        log.debug(
            "rope: Pandas parked for a %.2f m rope (seen %.2f m): hands travel %.2f m, bases %.2f m from "
            "the paths, margin %.2f m",
            self.params["length_m"],
            length,
            s,
            h,
            margin,
        )
        return bases, yaws, info

    # the steps of panda_bases, shared with lfd.sim.pipe.PipeWorld.panda_bases
    @staticmethod
    def _ends_under_starts(ends: np.ndarray, start: np.ndarray) -> np.ndarray:
        """The two seen ends (2, 3) m, reordered so that arm ``k`` takes the end under its start ``start[k]``.

        The order kept is the one with the smaller sum of the table-plane distances end-start.
        """
        start = np.asarray(start, float).reshape(2, 3)
        if np.linalg.norm(ends[0, :2] - start[0, :2]) + np.linalg.norm(ends[1, :2] - start[1, :2]) > np.linalg.norm(
            ends[0, :2] - start[1, :2]
        ) + np.linalg.norm(ends[1, :2] - start[0, :2]):
            ends = ends[::-1]
        return ends

    def _pull_dirs(self, pts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """Unit pull directions ``o_k`` (2, 3), in the table plane (z = 0): from the centroid of the cloud
        ``pts`` (N, 3) m within :attr:`TAIL_WINDOW_M` of end ``E_k`` to ``E_k``."""
        o = np.zeros((2, 3))
        for k in range(2):
            tail = pts[np.linalg.norm(pts[:, :2] - ends[k, :2], axis=1) <= self.TAIL_WINDOW_M, :2]
            v = ends[k, :2] - tail.mean(0)
            o[k, :2] = v / max(float(np.linalg.norm(v)), 1e-9)
        return o

    def _tight_knot_travel(self, pts: np.ndarray, cam: Camera, ends: np.ndarray) -> tuple[float, float, float]:
        """The rope's length ``L`` read from its silhouette, the tight knot's span ``S`` and each hand's travel
        ``s``, m (see :meth:`panda_bases`)."""
        from lfd.sim.params import ROPE_TIGHT_KNOT_TAKEUP_DIAMETERS

        pix = 2.0 * math.tan(math.radians(cam.fov_deg) / 2.0) / cam.height  # pixel size over depth
        d = 2.0 * self.r
        length = float(np.sum(((cam.eye[2] - pts[:, 2]) * pix) ** 2) / d)
        span = length - ROPE_TIGHT_KNOT_TAKEUP_DIAMETERS * d
        s = max(0.0, (span - float(np.linalg.norm(ends[1, :2] - ends[0, :2]))) / 2.0)
        return length, span, s

    @staticmethod
    def _setback(s: float) -> tuple[float, float]:
        """Distance ``h`` (m) of a base from the middle of its hand's path of length ``s`` (m) that centres the path
        in the fingers-down annulus ``[r_in, r_out]`` (:data:`lfd.sim.params.PANDA_DOWN_REACH_M`), and the margin
        ``m = h - r_in`` (m) left at the path's middle and ends."""
        from lfd.sim.params import PANDA_DOWN_REACH_M

        r_in, r_out = PANDA_DOWN_REACH_M
        A = r_in + r_out
        h = (A * A - s * s / 4.0) / (2.0 * A)
        margin = h - r_in
        return h, margin

    @staticmethod
    def _bases_beside(
        ends: np.ndarray, o: np.ndarray, s: float, h: float, side: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Bases (2, 3) m and yaws (2,) rad: on the perpendicular bisector of each hand's path
        ``[E_k, E_k + s o_k]``, at ``h`` from it on the side that ``side[k]`` (2,) points to, facing the
        path's middle."""
        bases = np.zeros((2, 3))
        yaws = np.zeros(2)
        for k in range(2):
            n = np.array([o[k, 1], -o[k, 0], 0.0])
            if n[:2] @ side[k] < 0:
                n = -n
            bases[k, :2] = (ends[k] + o[k] * s / 2.0 + n * h)[:2]
            yaws[k] = math.atan2(-n[1], -n[0])
        return bases, yaws

    # -- building ------------------------------------------------------------------------
    def _build_static(self) -> None:
        """Hook: add static scene bodies before the rope is created."""

    def _initial_nodes(self):
        """Hook: initial centre-line (N+1, 3) in world coordinates, or None for the knot."""
        return None

    def _build_chain(self, nodes: np.ndarray) -> None:
        cid, prm = self.cid, self.params
        chords = np.linalg.norm(np.diff(nodes, axis=0), axis=1)
        if np.max(np.abs(chords - self.L)) > 0.01 * self.L:
            nodes = chord_resample(nodes, self.L)  # capsule joints must start closed
        n_seg = nodes.shape[0] - 1
        m = prm["line_density_kg_m"] * self.L
        col = p.createCollisionShape(p.GEOM_CAPSULE, radius=self.r, height=self.L - 2 * self.r, physicsClientId=cid)
        vis = p.createVisualShape(
            p.GEOM_CAPSULE,
            radius=self.r,
            length=self.L - 2 * self.r,
            rgbaColor=[0.85, 0.3, 0.1, 1],
            physicsClientId=cid,
        )
        self.segments = []
        for i in range(n_seg):
            a, b = nodes[i], nodes[i + 1]
            ctr = (a + b) / 2
            q = _quat_z_to(b - a)
            sid = p.createMultiBody(m, col, vis, ctr.tolist(), q, useMaximalCoordinates=False, physicsClientId=cid)
            p.changeDynamics(
                sid,
                -1,
                lateralFriction=prm["friction"],
                linearDamping=prm["lin_damping"],
                angularDamping=prm["ang_damping"],
                physicsClientId=cid,
            )
            self.segments.append(sid)
        self.joints = []
        for i in range(n_seg - 1):
            j = p.createConstraint(
                self.segments[i],
                -1,
                self.segments[i + 1],
                -1,
                p.JOINT_POINT2POINT,
                [0, 0, 0],
                [0, 0, self.L / 2],
                [0, 0, -self.L / 2],
                physicsClientId=cid,
            )
            p.changeConstraint(j, maxForce=prm["joint_max_force_N"], physicsClientId=cid)
            self.joints.append(j)
        for i in range(n_seg):
            for k in (1, 2):
                if i + k < n_seg:
                    p.setCollisionFilterPair(self.segments[i], self.segments[i + k], -1, -1, 0, physicsClientId=cid)
        self.segment_mass = m

    # -- state ---------------------------------------------------------------------------
    def segment_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres (n,3) and unit axes (n,3) of the capsules."""
        pos = np.empty((len(self.segments), 3))
        ax = np.empty((len(self.segments), 3))
        for k, s in enumerate(self.segments):
            x, q = p.getBasePositionAndOrientation(s, physicsClientId=self.cid)
            pos[k] = x
            ax[k] = np.asarray(p.getMatrixFromQuaternion(q)).reshape(3, 3)[:, 2]
        return pos, ax

    def nodes(self) -> np.ndarray:
        """Rope centre-line nodes (n_seg+1, 3): the ends and the joint points."""
        c, ax = self.segment_poses()
        lo = c - ax * self.L / 2
        hi = c + ax * self.L / 2
        out = np.empty((len(c) + 1, 3))
        out[0] = lo[0]
        out[-1] = hi[-1]
        out[1:-1] = (hi[:-1] + lo[1:]) / 2
        return out

    def stretch_ratio(self) -> float:
        """Largest (segment length + joint gap) / segment length."""
        c, ax = self.segment_poses()
        gap = np.linalg.norm((c[:-1] + ax[:-1] * self.L / 2) - (c[1:] - ax[1:] * self.L / 2), axis=1)
        return float(1.0 + (gap.max() if gap.size else 0.0) / self.L)

    # -- World hooks ---------------------------------------------------------------------
    def grasp_target(self, arm: int, pos: np.ndarray):
        """The rope end within 4 cm of the fingertip centre ``pos`` (3,) m: the point of its end
        segment's axis nearest to the fingertip centre (where closing fingers take the rope), as
        ``(segment body, -1, local point)``; None beyond 4 cm."""
        nd = self.nodes()[[0, -1]]
        d = np.linalg.norm(nd - pos, axis=1)
        k = int(np.argmin(d))
        if d[k] > 0.04:
            return None
        body = self.segments[0] if k == 0 else self.segments[-1]
        c, ax = self.segment_poses()
        i = 0 if k == 0 else len(self.segments) - 1
        s = float(np.clip(np.dot(np.asarray(pos, float) - c[i], ax[i]), -self.L / 2, self.L / 2))
        return body, -1, (0.0, 0.0, s)

    def post_step(self, step: int) -> None:
        if step >= 0 and step % 10 == 0:
            f = []
            for g in self.robot.grasps:
                if g is not None:
                    f.append(float(np.linalg.norm(p.getConstraintState(g.cid, physicsClientId=self.cid)[:3])))
            self._tension.append(float(np.mean(f)) if f else 0.0)
            if len(self._tension) > max(1, int(0.1 / (10 * self.dt))):
                self._tension.pop(0)

    def check(self) -> None:
        self.robot.check()
        c, _ = self.segment_poses()
        if not np.all(np.isfinite(c)):
            raise SimulationDiverged(
                f"rope positions became NaN with dt={self.dt} s, segment mass={self.segment_mass * 1e3:.2f} g, "
                f"joint_max_force_N={self.params['joint_max_force_N']}: a bug in the rope world (lower dt_s or "
                "raise substeps)"
            )
        ratio = self.stretch_ratio()
        if ratio > self.params["max_stretch_ratio"]:
            raise SimulationDiverged(
                f"rope chain stretched to {ratio:.2f}x its segment length (> max_stretch_ratio="
                f"{self.params['max_stretch_ratio']}) with dt={self.dt} s, segment "
                f"mass={self.segment_mass * 1e3:.2f} g, "
                f"substeps={self.params['substeps']}, solver_iterations={self.params['solver_iterations']}, "
                f"max gripper Kp={self.robot._Kp_max:.4g} N/m: the chain must hold every force the robot can apply "
                "(grip limit grip_force_limit_N); this is a bug in the rope world: raise substeps or lower dt_s"
            )

    def metrics(self) -> dict[str, float]:
        tension = float(np.mean(self._tension)) if self._tension else 0.0
        return {**rope_metrics(self.nodes(), self.r, tension), **self.outcomes()}

    def camera(self) -> Camera:
        nd = self.nodes()
        ctr = (nd.min(0) + nd.max(0)) / 2
        h = self.params["camera_height_m"]
        return Camera(
            eye=(ctr[0], ctr[1] - 1e-3, h),
            target=(ctr[0], ctr[1], 0.0),
            up=(0, 1, 0),
            width=self.params["image_width"],
            height=self.params["image_height"],
        )

    def cloud(self) -> np.ndarray:
        """Rendered top-down point cloud of the rope (table filtered out), (P, 3) m."""
        return render_cloud(self.cid, self.camera(), self.segments, voxel_m=0.004)


def _quat_z_to(v) -> list[float]:
    """Quaternion (xyzw) rotating +z onto direction ``v``."""
    v = np.asarray(v, float)
    v = v / np.linalg.norm(v)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ v)
    if c < -0.999999:
        return [1.0, 0.0, 0.0, 0.0]
    axis = np.cross(z, v)
    q = np.r_[axis, 1.0 + c]
    return list(q / np.linalg.norm(q))


# ------------------------------------------------------------------------------------------
# teacher
# ------------------------------------------------------------------------------------------
def rope_teacher_plan(
    world: RopeWorld, seed: int, params: dict | None = None, sample_dt: float = 0.01
) -> ControllerPlan:
    """Scripted demonstrator for knot tightening (privileged rope state).

    Stage 0 (reach and grasp, position-driven): both grippers move on
    minimum-jerk paths from their start poses to the two rope ends with a
    robot's default gains (``default_Kp_N_m``, ``default_Kv_N_s_m``) and close at the end of the stage.
    Stage 1 (tighten, force-driven): the hands pull outward along the tail
    directions until the knot jams, as a person tightens a knot: an outward
    feed-forward force ramps to ``pull_force_N`` while the stiffness drops to
    ``pull_axis_Kp_N_m`` along the pull (default 0: no target along it, so the
    rope, not a position, decides where the hands stop) and to ``pull_Kp_N_m``
    across it (the hands keep their line and rise by ``lift_m``). The planned
    motion (``pull_distance_m`` outward) only shapes the pull's speed through the
    damping. The knot is tightened by the force, not the positions (paper 001,
    Sec. VII: "the tightening of the knot is defined primarily by the force that
    is exerted").
    Stage 1 ends with ``hold_s`` of holding. Everything is in the rope's frame
    as a person sees it: the ends and the tails' directions. Speed, force,
    where the pull aims (``stop_jitter``) and a hand wobble vary with ``seed``,
    as a person's do.
    """
    from lfd.sim.params import check_params

    tp = check_params(params, ROPE_TEACHER_DEFAULTS, "rope teacher")
    rng = np.random.default_rng(10_000 + int(seed))
    m = world.robot.mass
    kp0 = float(world.params["default_Kp_N_m"])
    speed = 1.0 + rng.uniform(-tp["speed_jitter"], tp["speed_jitter"])
    t_reach = tp["reach_s"] * speed
    t_pull = tp["tighten_s"] * speed
    T = t_reach + t_pull + tp["hold_s"]
    t = np.arange(0.0, T + 1e-9, sample_dt)
    nd = world.nodes()
    ends = nd[[0, -1]]
    inner = nd[[3, -4]]
    out_dir = ends - inner
    out_dir[:, 2] = 0
    out_dir /= np.linalg.norm(out_dir, axis=1, keepdims=True)
    start, _ = world.robot.ee_pose()
    grasp_pt = ends.copy()
    # a person grasping the end from above stops the fingertips just clear of the table: the Franka Hand's
    # pads reach 8 mm below its fingertip centre (lfd.sim.robot, *Contacts*); at grasp_clearance_m = 12 mm
    # their lower edge is 4 mm above the table (the arm sags up to 2 mm below its target at the end of the
    # reach, measured), inside the 1 cm rope's height, so they close on it without scraping the table
    grasp_pt[:, 2] = np.maximum(grasp_pt[:, 2], tp["grasp_clearance_m"])
    # how far this person's pull motion aims (they stop where the knot jams: with no stiffness along the
    # pull, the outward force and the rope, not this target, decide where the hands end up)
    stop = tp["pull_distance_m"] * (1.0 + rng.uniform(-tp["stop_jitter"], tp["stop_jitter"], 2))
    pull_end = grasp_pt + out_dir * stop[:, None] + np.array([0, 0, tp["lift_m"]])
    n = 2
    pos = np.empty((t.size, n, 3))
    for k in range(n):
        reach = min_jerk(t, 0.0, t_reach, start[k], grasp_pt[k])
        pull = min_jerk(t, t_reach + 0.1, t_reach + t_pull, grasp_pt[k], pull_end[k])
        pos[:, k] = np.where((t <= t_reach)[:, None], reach, pull)
        pos[:, k] += (
            smooth_noise(rng, t, 3, tp["noise_m"])
            * np.clip(t / t_reach, 0, 1)[:, None]
            * (1 - np.clip((t - t_reach + 0.3) / 0.3, 0, 1) * (t < t_reach + 0.3))[:, None]
        )
    vel = np.gradient(pos, t, axis=0)
    s_pull = np.clip((t - t_reach - 0.1) / 0.5, 0.0, 1.0)  # ramp into the pull over 0.5 s
    kp = kp0 + (tp["pull_Kp_N_m"] - kp0) * s_pull
    # along the pull (the tail's horizontal direction d) the person holds no target: stiffness
    # pull_axis_Kp_N_m (0: a pure pull, the hands go until the knot jams); across it, pull_Kp_N_m
    dd = out_dir[:, :, None] * out_dir[:, None, :]  # (n, 3, 3) projector on the pull axis
    Kp = (
        kp[:, None, None, None] * np.eye(3)[None, None]
        + (s_pull * (tp["pull_axis_Kp_N_m"] - tp["pull_Kp_N_m"]))[:, None, None, None] * dd[None]
    )
    # damping: the robot's default at the default stiffness, critical (for the hand's mass) below it
    kv = np.array([critical_damping(k, m) for k in kp]) * (world.params["default_Kv_N_s_m"] / critical_damping(kp0, m))
    Kv = kv[:, None, None, None] * np.eye(3)[None, None] * np.ones((1, n, 1, 1))
    fmag = tp["pull_force_N"] * (1.0 + rng.uniform(-tp["force_jitter"], tp["force_jitter"], n))
    force = s_pull[:, None, None] * (fmag[None, :, None] * out_dir[None])
    grip = np.zeros((t.size, n), int)
    grip[t >= t_reach] = 1
    stage = (t >= t_reach).astype(int)
    return ControllerPlan(
        t,
        pos,
        vel,
        force,
        Kp,
        Kv,
        grip,
        stage,
        meta={
            "teacher": "rope_tighten",
            "speed": speed,
            "pull_force_N": fmag.tolist(),
            "pull_distance_m": stop.tolist(),
        },
    )
