"""Towel world: a cloth in PyBullet's deformable world, crumpled by a seeded drape, to be straightened.

How these choices were found (former values, measurements of earlier versions): ``docs/worlds.md``,
*Towel: how its choices were found*.

Model (reference notes ``pybullet_deformables.md``, Sec. 2b and 4)
------------------------------------------------------------------
* World: ``p.resetSimulation(p.RESET_USE_DEFORMABLE_WORLD)`` before loading anything (the only
  world where cloth coverage is a meaningful, non-saturated metric); ``dt_s`` = 1 ms (the
  deformable world needs >= 480 Hz). Floor: ``pybullet_data/plane.urdf`` (a ``GEOM_PLANE`` made
  with ``createCollisionShape`` bunches a flat cloth up on contact).
* Cloth: a generated grid ``.obj`` of ``width_m`` x ``height_m`` (paper 001: 68 x 42, 76 x 45,
  90 x 42 cm) at ``spacing_m`` = 4 cm, ``nx`` x ``ny`` nodes (18 x 11 = 198 at 68 x 42); node
  ``j nx + i`` is column ``i`` (x), row ``j`` (y), rows 0 and ``ny - 1`` the long edges
  (:func:`grid_mesh`; :meth:`TowelWorld.nodes` is (n, 3) m in this order). Mass
  ``m = areal_density_kg_m2 W H`` (0.9 kg/m^2, a terry towel), ``m_node = m / n``.
* Mass-spring model with bending springs, no NeoHookean. The springs are integrated explicitly,
  so their stiffness is the stability rule's ``k = stiffness_factor m_node / dt^2``
  (``stiffness_factor`` 0.85; k = 1.1 kN/m at 4 cm and 1 ms, proportional to spacing^2 / dt^2):
  the stiffest the step allows, as a real towel is nearly inextensible. Under the teacher's
  pulls an edge next to a pinch stretches below 1.5x; pulled harder, the towel slips out of the
  fingers at the grip limit (42 N) first. ``springDampingStiffness`` 0.1,
  ``springDampingAllDirections`` 0, friction 0.8, collision margin = spacing / 5, self-collision
  off by default (``self_collision``; on, it costs 15 %).
* Floating grippers: multibodies (in the deformable world PyBullet 3.2 applies
  ``applyExternalForce`` twice per step to a maximal-coordinate body, once to a multibody)
  without collisions, with the Panda's Cartesian inertia (``gripper_mass_kg`` 6.5 kg), force
  limit (``max_force_N`` 50 N) and the Franka Hand's grip limit (``grip_force_limit_N`` 42 N)
  (:mod:`lfd.sim.robot`). Grasping anchors the nearest cloth node (within 4 cm) and its rest-mesh
  neighbours with ``createSoftBodyAnchor``; release is ``removeConstraint`` (works in this world
  only). PyBullet's anchors have no force limit, so the grip limit is checked on the force the
  hand feels (``m a - F_applied``, filtered over 10 ms): beyond it the cloth slips out of the
  fingers (the anchors are removed, ``slipped`` recorded).
* ``mode="panda"``: the towel is crumpled exactly as in the floating mode; then the grippers are
  replaced by two Franka Pandas under Cartesian impedance through joint torques
  (:class:`lfd.sim.robot.PandaTaskSpace`), placed like a mobile robot parked in front of the
  towel, facing it, the same for both stages (the robot parks once): bases at
  ``x = c_x -+ (W/2 + panda_lateral_offset_m)``, ``y = c_y - panda_setback_m``, with ``c`` the
  centroid of the towel's rendered cloud (what the robot sees, not the node state). The Panda's
  fingers-down workspace at table height is an annulus about 0.3-0.8 m from its base; the lateral
  offset keeps a yawed towel's near corners out of its inner hole. ``panda_setback_m`` = 0.42 m and
  ``panda_lateral_offset_m`` = 0.3 m are the middle of the region (0.40-0.45 m x 0.25-0.35 m) in
  which the joint-space IK (:func:`lfd.sim.joint_execution.joint_trajectory`) reaches both
  stages' plans of the training demonstrations only (seed 0's five per stage) within 0.72 cm.
* Parking for the plan (:meth:`TowelWorld.park_for_plan`, called by
  :func:`lfd.sim.deformable.run_episode` and ``synthesize`` before the arms move): as a mobile
  manipulator places its base for the trajectory it is about to execute, the robot keeps this
  placement when the plan lies within its reach and otherwise drives both bases by the smallest
  shift (``PARK_SHIFTS_M``: up to 0.15 m towards or away from the towel, and 0.1 m wider or
  narrower) after which the per-step IK reaches every target within ``park_tol_m`` (1 cm).
  Nothing privileged: it looks at the plan only. Where a warped plan moves faster than the IK
  smoothing's band, the arm follows it with a lag (:func:`lfd.sim.joint_execution.joint_trajectory`,
  ``smoothed_tol_m``), not a refusal.
* A Panda's pinch anchors the cloth nodes to the fingertip-centre link (anchors to that link hold,
  and ``removeConstraint`` releases them, in the deformable world). The hands and fingers do not
  collide with the cloth (the pinch is the anchors; :mod:`lfd.sim.robot`, *Contacts*).
* Grip limit on the Pandas: the arms' joint torques do not single out the anchors' force, so the
  pull on a pinch is computed from the cloth itself, the mesh springs that cross the pinch's
  boundary, ``sum k (|e| - L0) e / |e|`` (:meth:`TowelWorld.pinch_force`), filtered over 10 ms as
  the floating gripper's; beyond ``grip_force_limit_N`` (42 N) the cloth slips out of the fingers
  (:meth:`TowelWorld.handle_slips`: the pinch is released, a :class:`lfd.sim.robot.Slip` recorded).
  Invariants (``tests/test_towel_grip.py``): this pull agrees with the arm's force estimated from
  its joint torques within 1 %, and a pinch pulled against a held far edge slips at 42 N with the
  cloth's edges stretched at most 1.3x (the divergence check refuses 2x).
* A grasp that closes with no cloth node within 4 cm (half the Franka Hand's 8 cm opening)
  pinches nothing: ``TowelWorld.grasp`` returns False and logs the distance (a missed grasp, an
  outcome the executors record).

Crumpling (seeded): a towel a person would straighten by its corners
--------------------------------------------------------------------
The flat towel is dropped from ``drop_height_m`` (3 cm: laid down, not thrown) onto
``n_bumps_min``..``n_bumps_max`` (3-4) static spheres of radius ``bump_radius_m`` (6 cm) whose
tops stand ``bump_height_m`` (10 cm) x U(0.75, 1.25) above the floor (the height of the folds a
towel keeps when it is dropped on a table and pushed together: a few cm to ~10 cm), under seeded
points of the towel's inner ``bump_region`` (45 %) of its half-width and half-height. The cloth
drapes over them for ``drape_s``, the spheres are removed and it settles for ``settle_s`` into a
few ridges and fold-overs. The inner region keeps the fold-overs off the corners: a fold
collapsing from a bump of height h throws cloth sideways by up to about h, so bumps at most
0.45 W/2 (15 cm at 68 cm) from the middle, plus their radius and height, leave the corners flat
on the table and on top. The yaw is U(-``yaw_max_rad``, +``yaw_max_rad``) = +-30 deg (0.52 rad)
about the robot-facing pose (row 0, a long edge, towards the robot at -y): a towel left in front
of a person is roughly square to them, and within +-30 deg the near long edge is still the nearer
of the two (its corners' mean y is the smaller one), so the demonstrator's choice of corners is
unambiguous. Invariants (``tests/test_towel_scenes.py``): coverage between 0.5 and 0.8 (crumpled,
not balled), the corners spread, every corner node on top of the cloth in the top-down cloud.
(``resetMeshData`` must not be used to crumple: it re-bases the rest shape.)

Stages and metrics
------------------
Stages: ``straighten`` (stage 1, from the crumpled heap) and ``fold`` (stage 2, from a flat towel
at a seeded pose; the teacher folds the near long edge onto the far one). Metrics:
``fold_error_m`` = mean top-down distance between mirrored node pairs across the middle row (0
for a perfect fold); ``coverage`` = top-down rasterised area of the mesh triangles on a 5 mm grid
(folded layers counted once) / (W H), 1.0 for a flat towel; ``straightened`` = the held-corner
span / W at the top of the lift, the moment before the lay (:meth:`TowelWorld.metrics`; 0 if the
two hands never held the cloth together, above 1 when the held edge is pulled taut past its rest
width). Divergence: NaN nodes, nodes faster than 20 m/s or an edge stretched more than
``max_stretch_ratio`` (2.0) raise ``SimulationDiverged``.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import tempfile
from dataclasses import dataclass

import numpy as np
import pybullet as p
import pybullet_data

from lfd.control.plan import ControllerPlan
from lfd.sim.errors import SimulationDiverged
from lfd.sim.params import (
    TOWEL_DEFAULTS,
    TOWEL_RANGES,
    TOWEL_TEACHER_DEFAULTS,
    TOWEL_TEACHER_RANGES,
    check_params,
    check_ranges,
    critical_damping,
)
from lfd.sim.pybullet_util import Camera, connect, min_jerk, render_cloud, smooth_noise
from lfd.sim.robot import GRAVITY, FloatingGrippers
from lfd.sim.world import World, demo_schema

log = logging.getLogger(__name__)

__all__ = [
    "TOWEL_DEFAULTS",
    "TOWEL_TEACHER_DEFAULTS",
    "TowelWorld",
    "towel_teacher_plan",
    "towel_fold_plan",
    "towel_straighten_plan",
    "towel_frame",
    "taut_edge_force",
    "near_edge_corners",
    "fold_error",
    "coverage_raster",
    "grid_mesh",
    "TOWEL_SCHEMA",
    "TOWEL_RANGES",
    "TOWEL_TEACHER_RANGES",
]

TOWEL_SCHEMA = demo_schema("towel", "(towel only)")


def grid_mesh(width_m: float, height_m: float, spacing_m: float) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Flat grid ``(vertices (n,3), triangles (m,3) int, nx, ny)`` centred at the origin, z = 0.

    Vertex ``j * nx + i`` sits at column ``i`` (x) and row ``j`` (y).
    """
    nx = max(2, int(round(width_m / spacing_m)) + 1)
    ny = max(2, int(round(height_m / spacing_m)) + 1)
    xs = np.linspace(-width_m / 2, width_m / 2, nx)
    ys = np.linspace(-height_m / 2, height_m / 2, ny)
    X, Y = np.meshgrid(xs, ys)
    V = np.c_[X.ravel(), Y.ravel(), np.zeros(nx * ny)]
    tris = []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a = j * nx + i
            b, c, d = a + 1, a + nx, a + nx + 1
            tris += [(a, b, d), (a, d, c)]
    return V, np.asarray(tris, int), nx, ny


def _write_obj(path: str, V: np.ndarray, F: np.ndarray) -> None:
    with open(path, "w") as fh:
        for v in V:
            fh.write(f"v {v[0]:.6f} {v[1]:.6f} {v[2]:.6f}\n")
        for f in F:
            fh.write(f"f {f[0] + 1} {f[1] + 1} {f[2] + 1}\n")


def coverage_raster(nodes: np.ndarray, tris: np.ndarray, area_m2: float, cell_m: float = 0.005) -> float:
    """Top-down covered area of the triangles (cells of ``cell_m`` whose centre lies in one) / ``area_m2``."""
    xy = np.asarray(nodes, float)[:, :2]
    lo = xy.min(0) - cell_m
    n = np.ceil((xy.max(0) + cell_m - lo) / cell_m).astype(int)
    grid = np.zeros((n[1], n[0]), bool)
    T = xy[tris]  # (m,3,2)
    for a, b, c in T:
        mn = np.floor((np.minimum(np.minimum(a, b), c) - lo) / cell_m).astype(int)
        mx = np.ceil((np.maximum(np.maximum(a, b), c) - lo) / cell_m).astype(int)
        gx = lo[0] + (np.arange(mn[0], mx[0]) + 0.5) * cell_m
        gy = lo[1] + (np.arange(mn[1], mx[1]) + 0.5) * cell_m
        if gx.size == 0 or gy.size == 0:
            continue
        PX, PY = np.meshgrid(gx, gy)
        v0, v1 = b - a, c - a
        den = v0[0] * v1[1] - v0[1] * v1[0]
        if abs(den) < 1e-14:
            continue
        dx, dy = PX - a[0], PY - a[1]
        s = (dx * v1[1] - dy * v1[0]) / den
        t = (v0[0] * dy - v0[1] * dx) / den
        inside = (s >= -1e-9) & (t >= -1e-9) & (s + t <= 1 + 1e-9)
        grid[mn[1] : mx[1], mn[0] : mx[0]] |= inside
    return float(grid.sum() * cell_m**2 / area_m2)


def fold_error(nodes: np.ndarray, nx: int, ny: int) -> float:
    """Fold quality of stage 2: mean top-down distance (m) between each node of the
    first half of the rows and its mirror node across the middle row (0 for a
    perfect fold of the long edge onto the opposite long edge)."""
    P = np.asarray(nodes, float).reshape(ny, nx, 3)[..., :2]
    h = ny // 2
    return float(np.linalg.norm(P[:h] - P[::-1][:h], axis=-1).mean())


class TowelWorld(World):
    """A towel (deformable-world mass-spring cloth) on the floor with two floating grippers or two Pandas.

    Parameters
    ----------
    params : dict, optional
        World parameters merged over :data:`TOWEL_DEFAULTS` (unknown keys raise; ranges in
        :data:`TOWEL_RANGES`), SI units: sizes in m (``width_m``, ``height_m``, ``spacing_m``),
        ``areal_density_kg_m2`` in kg/m^2, ``dt_s`` in s, forces in N, stiffnesses in N/m, angles in
        rad; ``mode`` is ``"floating"`` or ``"panda"``. The cloth may have at most 8000 nodes.
    seed : int
        Seeds the scene: the crumple (yaw, bump count, places and heights) or, at ``stage="fold"``,
        the flat towel's offset (+-3 cm) and yaw (+-0.15 rad).
    stage : {"straighten", "fold"}
        ``"straighten"``: the crumpled towel (stage 1); ``"fold"``: a flat towel at a seeded pose
        (stage 2; ``crumple`` is ignored).
    yaw_rad : float, optional
        Yaw (rad, in [-pi, pi]): builds the seed's scene as if its seeded yaw were 0 and turns it by
        ``yaw_rad`` about the vertical through the origin (towel, bumps and, for a flat towel, its
        seeded offset; every other draw stays the seed's): the same scene at another yaw, to test
        that the teacher acts in the towel's frame. The robot does not turn with it. None: the
        seeded yaw.

    Attributes
    ----------
    W, H : float
        Towel width and height (m).
    nx, ny : int
        Grid columns (along ``W``) and rows (along ``H``); node ``j * nx + i`` is column ``i``, row ``j``.
    rest_nodes : ndarray, shape (nx * ny, 3)
        The flat rest mesh (m), centred at the origin.
    tris, edges : ndarray of int, shapes (m, 3) and (e, 2)
        Mesh triangles and unique structural edges; ``rest_len`` (e,) their rest lengths (m).
    mass : float
        Towel mass (kg); ``k`` the spring stiffness (N/m) from the stability rule.
    robot : FloatingGrippers or PandaTaskSpace
        The two hands.
    """

    kind = "towel"
    check_every = 10

    def __init__(
        self, params: dict | None = None, seed: int = 0, stage: str = "straighten", yaw_rad: float | None = None
    ):
        """Build and settle the scene of ``seed`` at ``stage`` (parameters: see the class docstring)."""
        self.params = prm = self._checked_params(params, stage, yaw_rad)
        self.stage = stage
        if stage == "fold":  # stage 2 starts from the straightened (flat) towel, seeded pose
            prm = dict(prm, crumple=False)
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.dt = float(prm["dt_s"])
        self.W, self.H = float(prm["width_m"]), float(prm["height_m"])
        self.cid = cid = connect(self.dt, prm["solver_iterations"], deformable=True)
        p.setPhysicsEngineParameter(sparseSdfVoxelSize=0.25, physicsClientId=cid)
        # a GEOM_PLANE made with createCollisionShape lets cloth crumple up on contact (docs/worlds.md,
        # "Towel: how its choices were found"); pybullet_data's plane.urdf does not
        self.floor = p.loadURDF(pybullet_data.getDataPath() + "/plane.urdf", physicsClientId=cid)
        p.changeDynamics(self.floor, -1, lateralFriction=prm["friction"], physicsClientId=cid)
        obj = self._build_mesh(prm)
        base, orn, bumps = self._draw_pose(prm, stage, yaw_rad)
        V = self.rest_nodes
        self._load_cloth(prm, obj, base, orn)
        self._check_node_order(V, base, orn)
        self._reset_grasp_state()
        self._add_floating_grippers(prm)
        if prm["crumple"]:
            self._crumple(prm, bumps)
        else:
            self.settle(0.2)
        if prm["mode"] == "panda":
            self._mount_pandas()

    @staticmethod
    def _checked_params(params: dict | None, stage: str, yaw_rad: float | None) -> dict:
        """The world parameters merged over the defaults, every argument checked (ValueError naming it)."""
        prm = check_params(params, TOWEL_DEFAULTS, "towel world")
        check_ranges(prm, TOWEL_RANGES)
        if yaw_rad is not None and not (math.isfinite(float(yaw_rad)) and abs(float(yaw_rad)) <= math.pi):
            raise ValueError(
                f"TowelWorld(yaw_rad={yaw_rad!r}): the towel's yaw must be a finite angle in "
                "[-pi, pi] rad (None: the seeded yaw)"
            )
        n_nodes = (round(prm["width_m"] / prm["spacing_m"]) + 1) * (round(prm["height_m"] / prm["spacing_m"]) + 1)
        if n_nodes > 8000:
            raise ValueError(
                f"task.params.spacing_m={prm['spacing_m']} gives a {n_nodes}-node cloth (PyBullet's soft "
                "bodies need < 8000): use a coarser spacing_m"
            )
        if prm["n_bumps_min"] > prm["n_bumps_max"]:
            raise ValueError(f"task.params.n_bumps_min={prm['n_bumps_min']} exceeds n_bumps_max={prm['n_bumps_max']}")
        if stage not in ("straighten", "fold"):
            raise ValueError(f"towel stage must be 'straighten' or 'fold', got {stage!r}")
        if prm["mode"] not in ("floating", "panda"):
            raise ValueError(f"towel mode must be 'floating' or 'panda', got {prm['mode']!r}")
        return prm

    def _build_mesh(self, prm: dict) -> str:
        """The flat grid mesh, its edges, mass and spring stiffness; writes it as an ``.obj`` (returns its path)."""
        V, F, self.nx, self.ny = grid_mesh(self.W, self.H, prm["spacing_m"])
        self.tris = F
        self.rest_nodes = V
        e = np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
        self.edges = np.unique(np.sort(e, axis=1), axis=0)
        self.rest_len = np.linalg.norm(V[self.edges[:, 0]] - V[self.edges[:, 1]], axis=1)
        self.rest_edge = prm["spacing_m"]
        self.mass = prm["areal_density_kg_m2"] * self.W * self.H
        m_node = self.mass / len(V)
        self.k = prm["stiffness_factor"] * m_node / self.dt**2  # the explicit springs' stability rule
        self._tmp = tempfile.mkdtemp(prefix="lfd_towel_")
        obj = os.path.join(self._tmp, "towel.obj")
        _write_obj(obj, V, F)
        return obj

    def _draw_pose(self, prm: dict, stage: str, yaw_rad: float | None) -> tuple[list, tuple, list]:
        """The seeded pose the cloth is loaded at: ``(base (3,) m, orientation quaternion, bumps)``.

        Crumpled: yaw U(-``yaw_max_rad``, ``yaw_max_rad``), ``n_bumps_min``..``n_bumps_max`` bumps
        ``(x, y, top)`` (m) under the towel's inner ``bump_region`` with tops ``bump_height_m`` x
        U(0.75, 1.25), the cloth ``drop_height_m`` above the highest top. Flat: 5 mm above the floor,
        offset U(-3, 3) cm and yaw U(-0.15, 0.15) rad at ``stage="fold"``, none otherwise; no bumps.
        ``yaw_rad`` replaces the drawn yaw (drawn all the same: the seed's stream) and turns the draws
        about the origin.
        """
        rng = self.rng
        bumps: list[tuple[float, float, float]] = []
        if prm["crumple"]:
            # seeded crumple (see the module docstring): yaw facing the robot side within
            # +-yaw_max_rad, a few low bumps under the towel's inner region, dropped from a low height
            yaw = rng.uniform(-prm["yaw_max_rad"], prm["yaw_max_rad"])  # drawn always: the seed's stream
            yaw = yaw if yaw_rad is None else float(yaw_rad)
            n_b = int(rng.integers(prm["n_bumps_min"], prm["n_bumps_max"] + 1))
            c, s = math.cos(yaw), math.sin(yaw)
            Rz = np.array([[c, -s], [s, c]])
            inner = prm["bump_region"] * np.array([self.W / 2, self.H / 2])
            for _ in range(n_b):
                xy = Rz @ rng.uniform(-inner, inner)
                top = prm["bump_height_m"] * rng.uniform(0.75, 1.25)
                bumps.append((float(xy[0]), float(xy[1]), float(top)))
            base = [0.0, 0.0, max(b[2] for b in bumps) + prm["drop_height_m"]]
        else:
            jit = stage == "fold"
            off = rng.uniform(-0.03, 0.03, 2) if jit else np.zeros(2)
            base = [float(off[0]), float(off[1]), 0.005]
            yaw = rng.uniform(-0.15, 0.15) if jit else 0.0
            yaw = yaw if yaw_rad is None else float(yaw_rad)
            if yaw_rad is not None:  # turned about the origin, as the crumpled scene
                off = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]) @ off
                base = [float(off[0]), float(off[1]), 0.005]
        orn = p.getQuaternionFromEuler([0, 0, yaw])
        return base, orn, bumps

    def _load_cloth(self, prm: dict, obj: str, base: list, orn: tuple) -> None:
        """Load the mesh ``obj`` as PyBullet's mass-spring soft body at ``base``, ``orn``."""
        cid = self.cid
        self.towel = p.loadSoftBody(
            obj,
            basePosition=base,
            baseOrientation=orn,
            scale=1.0,
            mass=self.mass,
            useNeoHookean=0,
            useBendingSprings=1,
            useMassSpring=1,
            springElasticStiffness=self.k,
            springDampingStiffness=prm["damping_stiffness"],
            springDampingAllDirections=0,
            useSelfCollision=int(bool(prm["self_collision"])),
            frictionCoeff=prm["friction"],
            useFaceContact=1,
            collisionMargin=prm["spacing_m"] / 5,
            physicsClientId=cid,
        )
        p.changeVisualShape(self.towel, -1, rgbaColor=[0.2, 0.5, 0.9, 1], flags=0, physicsClientId=cid)

    def _reset_grasp_state(self) -> None:
        """No pinch held, nothing measured yet for ``straightened``."""
        self.anchors: list[list[int]] = [[], []]
        #: per arm: the pinched node indices (empty when open) and the edges from them to the rest of
        #: the cloth, ``(inside, outside, rest length)`` (see :meth:`pinch_force`)
        self.pinched: list[np.ndarray] = [np.zeros(0, int), np.zeros(0, int)]
        self._pinch_centre = [-1, -1]  # per arm: the node nearest the fingers when they closed (-1: open)
        self._pinch_edges: list[tuple | None] = [None, None]
        self._pinch_felt = np.zeros((2, 3))  # low-pass filtered pinch force per arm (N), the Pandas' grip check
        # the held edge's highest point while both hands pinch, and the held-corner span the last time
        # the edge was within TOP_TOL_M of it (m): the ``straightened`` metric (:meth:`metrics`)
        self._held_top = -np.inf
        self._span_top = 0.0
        self._nodes_cache: tuple[int, np.ndarray] | None = None

    def _add_floating_grippers(self, prm: dict) -> None:
        """Two floating hands 10 cm in front of the near corners, 0.3 m up, not colliding with the cloth."""
        start = np.array([[-self.W / 2, -self.H / 2 - 0.1, 0.3], [self.W / 2, -self.H / 2 - 0.1, 0.3]])
        self.robot = FloatingGrippers(
            self.cid,
            start,
            self.dt,
            mass_kg=prm["gripper_mass_kg"],
            collide=False,
            maximal=False,
            half_extents_m=(0.015, 0.015, 0.015),
            max_force_N=prm["max_force_N"],
            grip_force_limit_N=prm["grip_force_limit_N"],
        )
        self._ee_link = -1

    def _crumple(self, prm: dict, bumps: list) -> None:
        """Drape the cloth over static spheres of ``bump_radius_m`` whose tops are ``bumps``' (x, y, top),
        for ``drape_s``; remove them and let it settle for ``settle_s``."""
        cid = self.cid
        r = prm["bump_radius_m"]
        col = p.createCollisionShape(p.GEOM_SPHERE, radius=r, physicsClientId=cid)
        ids = []
        for bx, by, top in bumps:
            b = p.createMultiBody(0, col, -1, [bx, by, top - r], physicsClientId=cid)
            p.changeDynamics(b, -1, lateralFriction=prm["friction"], physicsClientId=cid)
            ids.append(b)
        self.bumps = np.asarray(bumps)
        self.settle(prm["drape_s"])
        for b in ids:
            p.removeBody(b, physicsClientId=cid)
        self.settle(prm["settle_s"])

    #: Base shifts (towards the towel along +y, outwards along x per arm), m, the parked robot may
    #: drive by to reach its plan (:meth:`park_for_plan`), nearest first.
    PARK_SHIFTS_M = tuple(
        sorted(
            ((dy, dx) for dy in (0.0, 0.05, -0.05, 0.1, -0.1, 0.15, -0.15) for dx in (0.0, -0.1, 0.1)),
            key=lambda s: (abs(s[0]) + abs(s[1]), -s[0], s[1]),
        )
    )

    def _mount_pandas(self, shift_m=(0.0, 0.0)) -> None:
        """Replace the floating grippers (or the Pandas) by two Pandas parked in front of the towel,
        moved by ``shift_m`` = (towards the towel, outwards) from the default placement."""
        from lfd.sim.robot import PandaArms, PandaTaskSpace

        prm, cid = self.params, self.cid
        for b in self.robot.ids:
            p.removeBody(b, physicsClientId=cid)
        if not hasattr(self, "_park_centre"):
            self._park_centre = self.cloud()[:, :2].mean(0)  # in front of the towel the robot sees (no node state)
        c = self._park_centre
        dy, dx = float(shift_m[0]), float(shift_m[1])
        side = np.array([[-self.W / 2, 0.0], [self.W / 2, 0.0]])
        out = np.array([[-1.0, 0.0], [1.0, 0.0]])
        bases = np.c_[
            c + side + out * (prm["panda_lateral_offset_m"] + dx) - [0.0, prm["panda_setback_m"] - dy], np.zeros(2)
        ]  # x = c_x -+ (W/2 + offset + dx), y = c_y - (setback - dy)
        start = np.c_[c + side - [0.0, self.H / 2 + 0.1], np.full(2, 0.3)]  # as the floating grippers' start
        self.robot = PandaTaskSpace(cid, bases, [math.pi / 2, math.pi / 2], start, self.dt)
        self.robot.arms.grip_limit = float(prm["grip_force_limit_N"])
        self._ee_link = PandaArms.EE_LINK
        self.park_shift_m = (dy, dx)

    def park_for_plan(self, pos_m: np.ndarray, park_tol_m: float = 0.01) -> dict:
        """Park the arms where the fingertip path ``pos_m`` (T, 2, 3), m, is within reach.

        Tries the shifts of :attr:`PARK_SHIFTS_M` nearest first (the default placement first) and
        keeps the first whose per-step IK (:func:`lfd.sim.joint_execution.joint_trajectory` without
        smoothing, fingers down) reaches every target within ``park_tol_m``; if none does, the one
        with the smallest largest miss. A shift is evaluated by moving the path the opposite way in
        each arm's frame (the arms' kinematics do not depend on where the base stands), so only the
        chosen placement is remounted. Floating grippers need no parking. Returns ``park_shift_y_m``,
        ``park_shift_x_m`` and ``park_ik_error_m`` (the chosen placement's largest miss).
        """
        if self.params["mode"] != "panda":
            return {}
        from lfd.sim.joint_execution import joint_trajectory

        pos_m = np.asarray(pos_m, float)
        if pos_m.ndim != 3 or pos_m.shape[1:] != (2, 3):
            raise ValueError(f"pos_m must have shape (T, 2, 3), got {pos_m.shape}")
        arms = self.robot.arms
        q0, _ = arms.joint_state()
        down = np.asarray(p.getQuaternionFromEuler([math.pi, 0, 0]))
        quat = np.broadcast_to(down, pos_m.shape[:2] + (4,))
        t = np.arange(pos_m.shape[0], dtype=float)  # unused without smoothing
        cur = np.asarray(self.park_shift_m)
        out = np.array([-1.0, 1.0])
        best = None
        for dy, dx in self.PARK_SHIFTS_M:
            move = np.zeros((2, 3))
            move[:, 1] = -(dy - cur[0])  # the bases move +dy: the path moves -dy in their frames
            move[:, 0] = -(dx - cur[1]) * out  # the bases move outwards: the path moves inwards
            _, info = joint_trajectory(arms, pos_m + move, quat, t, q0, tol_m=10.0, smooth_s=0.0, return_info=True)
            err = info["max_fk_error_m"]
            if best is None or err < best[0]:
                best = (err, dy, dx)
            if err <= park_tol_m:
                break
        err, dy, dx = best
        if (dy, dx) != tuple(cur):
            self._mount_pandas((dy, dx))
            log.info(
                "towel: arms parked %+.2f m towards the towel, %+.2f m outwards, for the plan (IK miss %.1f cm)",
                dy,
                dx,
                100 * err,
            )
        return {"park_shift_y_m": float(dy), "park_shift_x_m": float(dx), "park_ik_error_m": float(err)}

    def _check_node_order(self, V, base, orn):
        R = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        expect = V @ R.T + np.asarray(base)
        got = self.nodes()
        if got.shape != expect.shape or np.abs(got - expect).max() > 1e-4:
            raise RuntimeError("PyBullet reordered the towel mesh nodes; coverage would be wrong")

    # -- state ---------------------------------------------------------------------------
    def nodes(self) -> np.ndarray:
        """Cloth node positions (n, 3) m (simulation mesh, obj vertex order)."""
        _, pos = p.getMeshData(self.towel, -1, flags=p.MESH_DATA_SIMULATION_MESH, physicsClientId=self.cid)
        return np.asarray(pos, float)

    def edge_stiffness(self) -> float:
        """Stiffness (N/m) of the towel held by the two corners of a long edge, pulled apart along it.

        The static in-plane stiffness of the rest mesh's spring network (every structural edge a
        spring of the world's ``k``, :attr:`k`, along its rest direction): the two corners' pinches
        (:meth:`grasp`'s node sets) move rigidly, one held, the other pulled along the edge; the
        linear solve gives its displacement per newton, whose inverse is returned. What a person
        feels as the towel's give when they pull its edge taut; it sets the teacher's damping along
        the edge (:func:`towel_straighten_plan`). About 0.2 kN/m for the 68 x 42 cm towel: the
        edge's own 17 springs in series (65 N/m) plus the rows below that share the pull.
        """
        if getattr(self, "_edge_k", None) is not None:
            return self._edge_k
        import scipy.sparse as sps
        import scipy.sparse.linalg as spla

        V = self.rest_nodes[:, :2]
        n = V.shape[0]
        i, j = self.edges[:, 0], self.edges[:, 1]
        d = V[j] - V[i]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        rows, cols, vals = [], [], []
        for a in range(2):
            for b in range(2):
                kab = self.k * d[:, a] * d[:, b]
                for (p_, q_), sgn in (((i, i), 1.0), ((j, j), 1.0), ((i, j), -1.0), ((j, i), -1.0)):
                    rows.append(2 * p_ + a)
                    cols.append(2 * q_ + b)
                    vals.append(sgn * kab)
        K = sps.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(2 * n, 2 * n))
        c0, c1 = 0, self.nx - 1

        def pinch(c):
            return np.nonzero(np.linalg.norm(self.rest_nodes - self.rest_nodes[c], axis=1) <= 1.01 * self.rest_edge)[0]

        held, pulled = pinch(c0), pinch(c1)
        if np.intersect1d(held, pulled).size:
            raise ValueError(
                f"the towel's corner pinches overlap (width_m={self.W} at spacing_m={self.rest_edge}): "
                "use a finer spacing_m, at least 4 mesh nodes along the width"
            )
        free = np.setdiff1d(np.arange(n), np.r_[held, pulled])
        # reduced coordinates: the free nodes' (x, y) and the pulled pinch's rigid (x, y); the held pinch is fixed
        m = 2 * free.size
        T = sps.lil_matrix((2 * n, m + 2))
        for r, f in enumerate(free):
            T[2 * f, 2 * r] = 1.0
            T[2 * f + 1, 2 * r + 1] = 1.0
        for q in pulled:
            T[2 * q, m] = 1.0
            T[2 * q + 1, m + 1] = 1.0
        T = T.tocsr()
        Kr = (T.T @ K @ T).tocsc()
        f = np.zeros(m + 2)
        f[m] = 1.0  # 1 N along the edge (+x in the rest mesh) on the pulled corner
        u = spla.spsolve(Kr, f)
        self._edge_k = float(1.0 / u[m])
        return self._edge_k

    def corner_indices(self) -> tuple[int, int, int, int]:
        """Node indices of the corners (row 0 left, row 0 right, last row left, last row right)."""
        nx, ny = self.nx, self.ny
        return 0, nx - 1, (ny - 1) * nx, ny * nx - 1

    # -- World hooks ---------------------------------------------------------------------
    #: Radius (m) within which closing fingers find cloth to pinch: half the Franka Hand's 8 cm
    #: maximum opening (datasheet), the farthest a node between the open fingers lies from their centre.
    PINCH_RADIUS_M = 0.04
    #: Time constant (s) of the low-pass filter on the force a pinch transmits before it is compared
    #: with the grip limit: the floating gripper's 10 ms (:meth:`lfd.sim.robot.FloatingGrippers.step`).
    PINCH_FILTER_S = 0.01

    def grasp(self, arm: int) -> bool:
        """Pinch: anchor the nearest node (within :attr:`PINCH_RADIUS_M`) and its rest-mesh neighbours (a
        ~3 cm pinch). Returns False, a missed grasp (logged at info level with the distance), when no
        node lies within the radius."""
        pos, _ = self.robot.ee_pose()
        nd = self.nodes()
        d = np.linalg.norm(nd - pos[arm], axis=1)
        k = int(np.argmin(d))
        if d[k] > self.PINCH_RADIUS_M:
            log.info(
                "towel: gripper %d closed %.1f cm from the nearest cloth node (pinch radius %.0f cm): missed grasp",
                arm,
                100 * d[k],
                100 * self.PINCH_RADIUS_M,
            )
            return False
        rest_d = np.linalg.norm(self.rest_nodes - self.rest_nodes[k], axis=1)
        nodes = np.nonzero(rest_d <= 1.01 * self.rest_edge)[0]
        for j in nodes:
            a = p.createSoftBodyAnchor(self.towel, int(j), self.robot.ids[arm], self._ee_link, physicsClientId=self.cid)
            self.anchors[arm].append(a)
        self.pinched[arm] = nodes
        self._pinch_centre[arm] = k
        inside = np.isin(self.edges, nodes)
        cut = inside[:, 0] ^ inside[:, 1]  # edges with exactly one end in the pinch
        e = self.edges[cut]
        flip = ~inside[cut, 0]
        e[flip] = e[flip][:, ::-1]  # (pinched node, unpinched node)
        self._pinch_edges[arm] = (e[:, 0], e[:, 1], self.rest_len[cut])
        self._pinch_felt[arm] = 0.0
        self.robot.hold_anchors(arm)
        return True

    def release(self, arm: int) -> None:
        for a in self.anchors[arm]:
            p.removeConstraint(a, physicsClientId=self.cid)
        self.anchors[arm] = []
        self.pinched[arm] = np.zeros(0, int)
        self._pinch_centre[arm] = -1
        self._pinch_edges[arm] = None
        self._pinch_felt[arm] = 0.0
        self.robot.release(arm)

    def _nodes_now(self) -> np.ndarray:
        """:meth:`nodes`, read once per physics step (the grip check and the span share it)."""
        step = int(getattr(self.robot, "steps", 0))
        if self._nodes_cache is None or self._nodes_cache[0] != step:
            self._nodes_cache = (step, self.nodes())
        return self._nodes_cache[1]

    def pinch_force(self, arm: int) -> np.ndarray:
        """Force (3,), N, with which the rest of the cloth pulls on the nodes pinched by ``arm``.

        PyBullet's soft-body anchors are constraints without a force limit or a force readout, so the
        pull is computed from the mesh springs that cross the pinch's boundary: every structural edge
        from a pinched node ``i`` to an unpinched node ``j`` pulls ``i`` with ``k (|e| - L0) e / |e|``,
        ``e = x_j - x_i``, with the cloth's spring stiffness ``k`` (:attr:`k`, the same springs
        PyBullet integrates). Bending springs (PyBullet's default 0.1 N/m), spring damping
        (``damping_stiffness`` 0.1 N s/m times the edge's rate), gravity on the pinched nodes (a few
        grams) and floor contact are left out: each is below 1 % of the grip limit. Zero when open.
        """
        pe = self._pinch_edges[arm]
        if pe is None:
            return np.zeros(3)
        i, j, L0 = pe
        nd = self._nodes_now()
        e = nd[j] - nd[i]
        L = np.linalg.norm(e, axis=1)
        return (self.k * (L - L0) / np.maximum(L, 1e-12)) @ e

    def handle_slips(self) -> None:
        """Release the grasps whose object slipped out of the fingers (recorded in ``robot.slips``).

        On the Pandas the towel's pinches are checked here (the arms check only their constraint
        grasps): the pull on a pinch (:meth:`pinch_force`), low-pass filtered over
        :attr:`PINCH_FILTER_S`, beyond the grip limit ``grip_force_limit_N`` (42 N: the Franka Hand's
        70 N continuous grasp force x friction 0.3 x two pads) makes the cloth slip out of the
        fingers: the pinch is released and a :class:`lfd.sim.robot.Slip` recorded, as the floating
        grippers do with the force they feel (:meth:`lfd.sim.robot.FloatingGrippers.slipped_arms`).
        """
        if self.params["mode"] == "panda" and any(pe is not None for pe in self._pinch_edges):
            from lfd.sim.robot import Slip

            a = min(1.0, self.dt / self.PINCH_FILTER_S)
            limit = float(self.robot.grip_limit)
            for arm in range(2):
                if self._pinch_edges[arm] is None:
                    continue
                self._pinch_felt[arm] += a * (self.pinch_force(arm) - self._pinch_felt[arm])
                f = float(np.linalg.norm(self._pinch_felt[arm]))
                if f > limit:
                    self.robot.slips.append(Slip(arm, int(self.robot.steps), f))
                    log.info(
                        "towel: the cloth slipped out of gripper %d at t=%.3f s under %.1f N (grip limit %.0f N)",
                        arm,
                        self.robot.steps * self.dt,
                        f,
                        limit,
                    )
                    self.release(arm)
        super().handle_slips()

    #: Height band (m) below the held edge's highest point that counts as "at the top of the lift"
    #: for ``straightened``: twice the teacher's 5 mm hand wobble.
    TOP_TOL_M = 0.01

    def post_step(self, step: int) -> None:
        """Track the held-corner span at the top of the lift while both hands pinch (``straightened``)."""
        a, b = self._pinch_centre
        if step >= 0 and a >= 0 and b >= 0:
            nd = self._nodes_now()
            h = 0.5 * float(nd[a, 2] + nd[b, 2])
            self._held_top = max(self._held_top, h)
            if h >= self._held_top - self.TOP_TOL_M:
                self._span_top = float(np.linalg.norm(nd[a] - nd[b]))

    def check(self) -> None:
        self.robot.check()
        nd = self.nodes()
        if not np.all(np.isfinite(nd)):
            raise SimulationDiverged(self._advice("towel nodes became NaN"))
        e = self.edges
        ratio = float((np.linalg.norm(nd[e[:, 0]] - nd[e[:, 1]], axis=1) / self.rest_len).max())
        if ratio > self.params["max_stretch_ratio"]:
            raise SimulationDiverged(self._advice(f"a towel edge stretched to {ratio:.2f}x its rest length"))

    def _advice(self, what: str) -> str:
        m_node = self.mass / self.nodes().shape[0]
        return (
            f"{what} with dt={self.dt} s, spring k={self.k:.4g} N/m, node mass={m_node * 1e3:.3g} g "
            f"(k*dt^2/m={self.k * self.dt**2 / m_node:.3g}, must stay <= ~0.85), max gripper "
            f"Kp={self.robot._Kp_max:.4g} N/m: lower stiffness_factor or dt_s, raise areal_density_kg_m2, "
            "or lower the gripper gains/forces"
        )

    def metrics(self) -> dict[str, float]:
        """Task metrics of the current state (see the module docstring).

        ``straightened``: the held-corner span / W at the end of the stretch, the moment before the
        lay: the distance between the two pinched nodes (each pinch's node nearest the fingers when
        they closed, the corner a demonstrator takes) the last time, while both hands held the cloth,
        that the held edge was at the top of its lift (within :attr:`TOP_TOL_M` of its highest
        point); the lay lowers it from there. 0 if the hands never held the cloth together; above 1
        the held edge is stretched past its rest width (taut). Read from the cloth's state, so the
        same for any plan.
        """
        nd = self.nodes()
        return {
            "coverage": coverage_raster(nd, self.tris, self.W * self.H),
            "straightened": self._span_top / self.W,
            "height_max_m": float(nd[:, 2].max()),
            "fold_error_m": fold_error(nd, self.nx, self.ny),
            **self.outcomes(),
        }

    def camera(self) -> Camera:
        nd = self.nodes()
        ctr = (nd.min(0) + nd.max(0)) / 2
        return Camera(
            eye=(ctr[0], ctr[1] - 1e-3, 1.2),
            target=(ctr[0], ctr[1], 0.0),
            up=(0, 1, 0),
            width=self.params["image_width"],
            height=self.params["image_height"],
        )

    def cloud(self) -> np.ndarray:
        """Rendered top-down point cloud of the towel (floor filtered out), (P, 3) m."""
        return render_cloud(self.cid, self.camera(), [self.towel], voxel_m=0.005)

    def close(self) -> None:
        super().close()
        if getattr(self, "_tmp", None):
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None


def _grasp_kp(world: TowelWorld, tp: dict) -> float:
    """The teacher's position-driven spring (N/m): the robot's default stiffness."""
    return float(world.params["default_Kp_N_m"])


def _damping(Kp: np.ndarray, m: float, world: TowelWorld) -> np.ndarray:
    """Damping matrices (T, 3, 3) along the principal axes of ``Kp`` (T, 3, 3): the robot's default
    damping at its default stiffness, critical for the hand's mass ``m`` at other stiffnesses."""
    kp0 = float(world.params["default_Kp_N_m"])
    scale = float(world.params["default_Kv_N_s_m"]) / critical_damping(kp0, m)
    Kv = np.empty_like(Kp)
    for i in range(Kp.shape[0]):
        w, U = np.linalg.eigh(Kp[i])
        Kv[i] = (U * (2.0 * scale * np.sqrt(np.maximum(w, 0) * m))) @ U.T
    return Kv


def towel_teacher_plan(
    world: TowelWorld, seed: int, params: dict | None = None, sample_dt: float = 0.01
) -> ControllerPlan:
    """Scripted demonstrator for the world's stage (``straighten`` or ``fold``)."""
    if world.stage == "fold":
        return towel_fold_plan(world, seed, params, sample_dt)
    return towel_straighten_plan(world, seed, params, sample_dt)


def towel_fold_plan(
    world: TowelWorld, seed: int, params: dict | None = None, sample_dt: float = 0.01
) -> ControllerPlan:
    """Scripted folding demonstrator (stage 2): fold the near long edge onto the far one.

    Stage 0 (reach, position-driven): the two corners of row 0. Stage 1 (fold):
    lift them by ``0.35 H`` on a half-circle-like path over the towel and put
    them down on the two corners of the last row, with a soft spring along the
    edge and a small outward force keeping the edge stretched (force-driven).
    Stage 2 (release): open and hold.
    """
    tp = check_params(params, TOWEL_TEACHER_DEFAULTS, "towel teacher")
    rng = np.random.default_rng(31_000 + int(seed))
    sp = 1.0 + rng.uniform(-tp["speed_jitter"], tp["speed_jitter"])
    tr, tf, trel = tp["reach_s"] * sp, (tp["lift_s"] + tp["lay_s"]) * sp, tp["release_s"]
    t = np.arange(0.0, tr + tf + trel + 1e-9, sample_dt)
    nd = world.nodes()
    c0, c1, c2, c3 = world.corner_indices()
    src, dst = nd[[c0, c1]], nd[[c2, c3]]
    ax = src[1] - src[0]
    ax[2] = 0
    ax /= np.linalg.norm(ax)
    start, _ = world.robot.ee_pose()
    pos = np.empty((t.size, 2, 3))
    s = np.clip((t - tr) / tf, 0, 1)
    h = 10 * s**3 - 15 * s**4 + 6 * s**5
    for k in range(2):
        a = min_jerk(t, 0, tr, start[k], src[k] + [0, 0, 0.005])
        arc = src[k] + (dst[k] - src[k]) * h[:, None]
        arc[:, 2] = src[k][2] + 0.005 + 0.35 * world.H * np.sin(np.pi * h) + (dst[k][2] - src[k][2] + 0.01) * h
        pos[:, k] = np.where((t <= tr)[:, None], a, arc)
        pos[:, k] += smooth_noise(rng, t, 3, tp["noise_m"]) * ((t > tr + 0.2) & (t < tr + tf - 0.2))[:, None]
    vel = np.gradient(pos, t, axis=0)
    m = world.robot.mass
    ramp = np.clip((t - tr) / 0.3, 0, 1) * (t < tr + tf)
    P_ax = np.outer(ax, ax)
    kg = _grasp_kp(world, tp)
    kax = kg + (tp["spread_Kp_N_m"] - kg) * ramp
    Kp = (kg * (np.eye(3) - P_ax))[None] + kax[:, None, None] * P_ax[None]
    Kv = np.repeat(_damping(Kp, m, world)[:, None], 2, axis=1)
    Kp = np.repeat(Kp[:, None], 2, axis=1)
    fmag = 0.5 * tp["stretch_force_N"] * (1 + rng.uniform(-tp["force_jitter"], tp["force_jitter"], 2))
    force = np.zeros((t.size, 2, 3))
    force[:, 0] = -(fmag[0] * ramp)[:, None] * ax
    force[:, 1] = (fmag[1] * ramp)[:, None] * ax
    grip = ((t >= tr) & (t < tr + tf)).astype(int)[:, None] * np.ones((1, 2), int)
    stage = np.searchsorted(np.array([tr, tr + tf]), t, side="right")
    return ControllerPlan(
        t,
        pos,
        vel,
        force,
        Kp,
        Kv,
        grip,
        stage,
        meta={"teacher": "towel_fold", "speed": sp, "stretch_force_N": fmag.tolist()},
    )


def towel_frame(world: TowelWorld) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The towel's frame as the demonstrator sees it: ``(origin (3,), ex (3,), ey (3,), yaw)``.

    ``ex`` (horizontal unit vector) runs along the towel's long edges, from the left to the right
    corner of the near edge (:func:`near_edge_corners`): the mean direction of its two long edges,
    near and far corner pairs taken in the same columns, so a fold that drags one corner shifts it
    by half as much; ``ey`` is ``ex`` turned by +90 deg (away from the robot); ``yaw`` = atan2 of
    ``ex`` (rad). ``origin`` is the centroid of the cloth (the heap, at z = 0). All from the corners
    and the cloth the person sees (here the node state, the demonstrator's eyes); nothing from the
    seed.
    """
    nd = world.nodes()
    left, right = near_edge_corners(world)
    c0, c1, c2, c3 = world.corner_indices()
    other = {c0: c2, c1: c3, c2: c0, c3: c1}  # the corner at the other end of the same short edge
    v = (nd[right] - nd[left]) + (nd[other[right]] - nd[other[left]])
    v[2] = 0.0
    n = float(np.linalg.norm(v))
    if not n > 1e-6:
        raise ValueError(
            "towel_frame: the towel's long edges have no horizontal direction (its corners "
            "coincide in the top view): the scene is not a towel a person can straighten"
        )
    ex = v / n
    ey = np.array([-ex[1], ex[0], 0.0])
    origin = np.r_[nd[:, :2].mean(0), 0.0]
    return origin, ex, ey, float(math.atan2(ex[1], ex[0]))


def taut_edge_force(weight_N: float, sag_fraction: float) -> float:
    """Outward force (N) per hand that holds a hanging towel's top edge to a sag of ``sag_fraction``
    of its span.

    The held edge with the cloth hanging from it is taken as a cable of span ``W`` under the towel's
    weight spread uniformly along it, ``w = m g / W``; its horizontal tension for a mid-span sag
    ``s`` is ``T = w W^2 / (8 s)`` (the parabolic cable), the outward pull of each hand::

        T = m g W / (8 s) = m g / (8 sag_fraction)

    so the taut edge needs a pull proportional to the weight and independent of the size. The cable
    carries the whole weight through the edge, an upper bound (the cloth carries part of it in
    membrane stress down to the corners), so the pull errs towards taut.
    """
    if not (weight_N > 0 and 0 < sag_fraction < 1):
        raise ValueError(
            f"taut_edge_force: weight_N must be > 0 and sag_fraction in (0, 1), got {weight_N}, {sag_fraction}"
        )
    return float(weight_N / (8.0 * sag_fraction))


def towel_straighten_plan(
    world: TowelWorld, seed: int, params: dict | None = None, sample_dt: float = 0.01
) -> ControllerPlan:
    """Scripted straightening demonstrator (stage 1 of the towel task), in the towel's frame.

    A person facing the crumpled towel from the robot's side. Everything is expressed in the towel's
    frame as seen (:func:`towel_frame`: origin at the heap's centroid, ``ex`` along its long edges,
    ``ey`` away from the robot, the yaw from the corners), so a towel turned by an angle gets the
    same demonstration turned by that angle (``tests/test_towel_scenes.py``). Precise where the task
    is geometric, compliant where it is defined by force (paper 001, Sec. VII: "the forces in our
    method were still able to stretch the towel despite the incorrect positions"):

    * Stage 0, reach and grasp (precise): both hands move to the corners of the near long edge
      (:func:`near_edge_corners`; left hand, left corner) at the robot's default stiffness
      ``default_Kp_N_m`` and close 5 mm above them. At test time nothing privileged is used: the
      grasp points are the warped demos' positions and :meth:`TowelWorld.grasp` pinches the node
      nearest the fingers, as the fingers would.
    * Stage 1, lift, stretch, hang. Lift (precise, ``lift_s``): the edge goes up to ``H -
      hem_rest_m`` at 0.2 H in front of the heap's near edge (origin - 0.7 H ``ey``), each hand keeping
      its corner's place along the edge, so the towel hangs slack from it with its lower edge still
      resting on the table (``hem_rest_m`` 3 cm), as a person lifts a towel until it hangs: lifted
      clear of the table, the towel would swing as a pendulum (period ~1 s, which the simulated cloth
      barely damps) and the lay would land it folded. Stretch (force-driven along ``ex``,
      ``stretch_s``): the hands turn compliant along the edge and pull it taut with the force a
      person uses on a hanging towel, :func:`taut_edge_force` of its weight ``m g`` at a sag of
      ``taut_sag_fraction`` (1/20) of the span, ``T = m g / (8 x 0.05) = 2.5 m g`` per hand (6.3 N
      for the 68 x 42 cm towel at 0.9 kg/m^2, whose weight is 2.5 N; 8.3 N at 90 x 42 cm), built up
      over the stretch. ``T`` stays below a fifth of the 42 N grip limit and of the arm's 50 N. Along
      the edge the hand is a soft spring ``spread_Kp_N_m`` (30 N/m, a fifth to a quarter of the
      towel's own stiffness between its corners, :meth:`TowelWorld.edge_stiffness`: 166 N/m at
      68 x 42 cm, 110 N/m at 90 x 42 cm) aimed at the span where the cloth balances the pull,
      ``W + T / k_edge`` (beyond the full width by the stretch the pull gives the cloth: 1.06 W at
      68 x 42 cm), so the spring neither adds to the pull nor holds it back and the pull decides
      where the hands stop; the damping along the edge is critical for the hand's mass on the taut
      towel, ``2 sqrt(k_edge m)`` (66 N s/m at 68 x 42 cm), so the hands take up the slack and meet
      the taut cloth without a rebound. The other two axes stay stiff (the edge held at the lift
      height, over the heap). Hang (``hang_s``): hold, so the towel hangs straight.
    * Stage 2, lay (the pull kept on, the edge stays taut): draw the held edge along ``ey`` by about
      its hanging length, 0.9 H, while lowering it to ``lay_height_m`` (``lay_s``): the cloth keeps
      hanging straight down from the hands and is laid on the table where it touches, behind the
      moving edge, across the heap's place (turned over: the held edge ends on the far side, 0.2 H
      beyond the heap's centroid, within the Panda's 0.80 m fingers-down reach at every yaw of the
      scenes).
    * Stage 3, release: open and hold.

    The variation a person has: speed (``speed_jitter``, every motion), force (``force_jitter``,
    per hand), where they stop (``stop_jitter``: the lay's length) and a hand wobble (``noise_m``,
    drawn in the towel's frame). The same plan in both modes (on the Pandas it is executed in joint
    space, :func:`lfd.sim.joint_execution.execute_joint_plan`). How the lift and the lay's start
    were chosen: ``docs/worlds.md``, *Towel: how its choices were found*.
    """
    tp = check_params(params, TOWEL_TEACHER_DEFAULTS, "towel teacher")
    check_ranges(tp, TOWEL_TEACHER_RANGES)
    rng = np.random.default_rng(30_000 + int(seed))
    tm = _straighten_times(tp, rng)
    t = np.arange(0.0, tm.end + 1e-9, sample_dt)
    nd = world.nodes()
    grasp_idx = near_edge_corners(world)
    corners = nd[list(grasp_idx)]
    origin, ax, lay_dir, yaw = towel_frame(world)
    weight = world.mass * GRAVITY  # what the person feels when they lift the towel
    pull = taut_edge_force(weight, tp["taut_sag_fraction"])
    fmag = pull * (1 + rng.uniform(-tp["force_jitter"], tp["force_jitter"], 2))
    k_edge = world.edge_stiffness()
    # the hands aim at the span where the cloth itself balances the pull (beyond its full width by the
    # stretch the pull gives it), so the soft spring neither adds to the pull nor holds it back
    half = 0.5 * (world.W + fmag.mean() / k_edge)
    stop = 1.0 + rng.uniform(-tp["stop_jitter"], tp["stop_jitter"])
    pos = _straighten_path(world, tp, rng, t, tm, corners, (origin, ax, lay_dir), half, stop)
    vel = np.gradient(pos, t, axis=0)
    Kp, Kv, kv_edge = _straighten_gains(world, tp, t, tm, ax, k_edge)
    force = _straighten_force(t, tm, ax, fmag)
    grip = ((t >= tm.tr) & (t < tm.tr + tm.tl + tm.ty)).astype(int)[:, None] * np.ones((1, 2), int)
    stage = np.searchsorted(np.array([tm.tr, tm.tr + tm.tl, tm.tr + tm.tl + tm.ty]), t, side="right")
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
            "teacher": "towel_straighten",
            "speed": tm.sp,
            "stretch_force_N": fmag.tolist(),
            "towel_weight_N": weight,
            "towel_yaw_rad": yaw,
            "edge_axis": ax.tolist(),
            "edge_stiffness_N_m": k_edge,
            "edge_damping_N_s_m": kv_edge,
            "target_span_m": 2 * half,
            "lay_stop": stop,
            "grasp_nodes": [int(i) for i in grasp_idx],
            "grasp_points_m": corners.tolist(),
            "heap_centroid_m": nd.mean(0).tolist(),
        },
    )


@dataclass(frozen=True)
class _StraightenTimes:
    """Phase durations (s) of :func:`towel_straighten_plan`; all but the hang and the release are
    scaled by the demonstrator's speed factor ``sp``."""

    sp: float  #: speed factor, 1 + U(-speed_jitter, speed_jitter)
    tr: float  #: stage 0: reach and grasp
    t_lift: float  #: stage 1: lift
    t_str: float  #: stage 1: stretch
    tl: float  #: stage 1 in all: lift + stretch + hang
    ty: float  #: stage 2: lay
    trel: float  #: stage 3: release

    @property
    def t_s0(self) -> float:
        """Start of the stretch (s)."""
        return self.tr + self.t_lift

    @property
    def t_s1(self) -> float:
        """End of the stretch (s)."""
        return self.tr + self.t_lift + self.t_str

    @property
    def t_lay(self) -> float:
        """Start of the lay (s)."""
        return self.tr + self.tl

    @property
    def end(self) -> float:
        """End of the plan (s)."""
        return self.tr + self.tl + self.ty + self.trel


def _straighten_times(tp: dict, rng: np.random.Generator) -> _StraightenTimes:
    """The phases' durations (s) from the teacher parameters, with the seeded speed (one draw of ``rng``)."""
    sp = 1.0 + rng.uniform(-tp["speed_jitter"], tp["speed_jitter"])
    tr, t_lift, t_str = tp["reach_s"] * sp, tp["lift_s"] * sp, tp["stretch_s"] * sp
    tl, ty, trel = t_lift + t_str + tp["hang_s"], tp["lay_s"] * sp, tp["release_s"]
    return _StraightenTimes(sp, tr, t_lift, t_str, tl, ty, trel)


def _straighten_path(
    world: TowelWorld,
    tp: dict,
    rng: np.random.Generator,
    t: np.ndarray,
    tm: _StraightenTimes,
    corners: np.ndarray,
    frame: tuple[np.ndarray, np.ndarray, np.ndarray],
    half: float,
    stop: float,
) -> np.ndarray:
    """Fingertip path (T, 2, 3), m, at times ``t`` (T,): reach the ``corners`` (2, 3), lift, stretch
    to ``half`` either side of the middle along ``ax``, hang, lay ``stop`` x 0.9 H along ``lay_dir``,
    with the hand wobble (two draws of ``rng`` per hand). ``frame`` = ``(origin, ax, lay_dir)``
    (:func:`towel_frame`)."""
    origin, ax, lay_dir = frame
    lift_h = world.H - tp["hem_rest_m"]
    # lift 0.2 H in front of the near edge (origin - H/2 ey): the lay then ends 0.2 H beyond the heap's
    # centroid, inside the arms' reach for the towel's yaw either way (see the docstring)
    mid = origin - lay_dir * 0.7 * world.H
    # lifted: each hand keeps its corner's offset along the edge (the cloth still slack); stretched: the
    # hands at the taut span, symmetric about the middle
    grasped = np.clip((corners - corners.mean(0)) @ ax, -half, half)
    up = [mid + ax * grasped[k] + [0, 0, lift_h] for k in range(2)]
    lift = [mid - ax * half + [0, 0, lift_h], mid + ax * half + [0, 0, lift_h]]
    Rz = np.array([[ax[0], lay_dir[0], 0.0], [ax[1], lay_dir[1], 0.0], [0.0, 0.0, 1.0]])  # towel -> world
    start, _ = world.robot.ee_pose()
    tr, ty, t_s0, t_s1, t_lay = tm.tr, tm.ty, tm.t_s0, tm.t_s1, tm.t_lay
    pos = np.empty((t.size, 2, 3))
    for k in range(2):
        a = min_jerk(t, 0, tr, start[k], corners[k] + [0, 0, 0.005])
        b = np.where(
            (t <= t_s0)[:, None],
            min_jerk(t, tr + 0.05, t_s0, corners[k] + [0, 0, 0.005], up[k]),
            min_jerk(t, t_s0, t_s1, up[k], lift[k]),
        )
        # lay as a person does: the towel hangs from the held edge with its lower edge on the table;
        # draw the edge along lay_dir by about its hanging length while lowering it to lay_height_m,
        # so the cloth keeps hanging straight down from the hands and is laid on the table where it
        # touches, behind the moving edge
        lay = lift[k] + lay_dir * 0.9 * world.H * stop + [0, 0, tp["lay_height_m"] - lift_h]
        c = min_jerk(t, t_lay, t_lay + ty, lift[k], lay)
        pos[:, k] = np.where((t <= tr)[:, None], a, np.where((t <= t_lay)[:, None], b, c))
        wobble = smooth_noise(rng, t, 3, tp["noise_m"]) @ Rz.T  # drawn in the towel's frame
        pos[:, k] += wobble * ((t > tr + 0.2) & (t < t_lay + ty))[:, None]
    return pos


def _straighten_gains(
    world: TowelWorld, tp: dict, t: np.ndarray, tm: _StraightenTimes, ax: np.ndarray, k_edge: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """Stiffness (N/m) and damping (N s/m), each (T, 2, 3, 3), and the edge damping ``kv_edge``.

    Every axis at the robot's default gains until the stretch; from its start until the end of the
    lay, along the edge ``ax`` the soft ``spread_Kp_N_m`` (blended in over 0.1 s) with damping
    critical for the hand's mass on the towel's edge stiffness ``k_edge``, ``2 sqrt(k_edge m)``.
    """
    m = world.robot.mass
    held = t < tm.t_lay + tm.ty
    soft = np.clip((t - tm.t_s0) / 0.1, 0, 1) * held  # compliant along the edge from the stretch on
    # stiffness along the edge drops (force-driven); the other axes stay stiff
    P_ax = np.outer(ax, ax)
    kg = _grasp_kp(world, tp)
    kax = kg + (tp["spread_Kp_N_m"] - kg) * soft
    Kp = (kg * (np.eye(3) - P_ax))[None] + kax[:, None, None] * P_ax[None]
    kv0 = float(world.params["default_Kv_N_s_m"])
    kv_edge = critical_damping(k_edge, m)  # the hand meets the taut towel without rebound
    kvax = kv0 + (kv_edge - kv0) * soft
    Kv = (kv0 * (np.eye(3) - P_ax))[None] + kvax[:, None, None] * P_ax[None]
    Kv = np.repeat(Kv[:, None], 2, axis=1)
    Kp = np.repeat(Kp[:, None], 2, axis=1)
    return Kp, Kv, kv_edge


def _straighten_force(t: np.ndarray, tm: _StraightenTimes, ax: np.ndarray, fmag: np.ndarray) -> np.ndarray:
    """Feed-forward force (T, 2, 3), N: each hand pulls outwards along ``ax`` with ``fmag`` (2,), built
    up linearly over the stretch and kept until the end of the lay."""
    held = t < tm.t_lay + tm.ty
    push = np.clip((t - tm.t_s0) / tm.t_str, 0, 1) * held  # the pull builds up over the stretch
    force = np.zeros((t.size, 2, 3))
    force[:, 0] = -(fmag[0] * push)[:, None] * ax
    force[:, 1] = (fmag[1] * push)[:, None] * ax
    return force


def near_edge_corners(world: TowelWorld) -> tuple[int, int]:
    """The two corners a person facing the towel from the robot's side (-y) takes: those of the near
    long edge (of the two long edges, rows 0 and ny-1, the one whose corners' mean y is smaller), left
    corner (smaller x) first, for the left hand. Privileged node state: the demonstrator's eyes."""
    nd = world.nodes()
    c0, c1, c2, c3 = world.corner_indices()
    pair = (c0, c1) if nd[[c0, c1], 1].mean() <= nd[[c2, c3], 1].mean() else (c2, c3)
    return pair if nd[pair[0], 0] <= nd[pair[1], 0] else (pair[1], pair[0])
