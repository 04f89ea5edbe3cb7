"""Towel world: a cloth in PyBullet's deformable world, crumpled by a seeded drop, to be straightened.

Model (reference notes ``pybullet_deformables.md``, Sec. 2b and 4)
----------------------------------------------------------------
* ``p.resetSimulation(p.RESET_USE_DEFORMABLE_WORLD)`` before loading anything
  (the only world where cloth coverage is a meaningful, non-saturated metric).
* A generated grid ``.obj`` of ``width_m`` x ``height_m`` (paper: 68 x 42,
  76 x 45, 90 x 42 cm) at ``spacing_m`` = 4 cm (198 nodes for 68 x 42).
* Mass = ``areal_density_kg_m2`` (0.9 kg/m^2, a terry towel) x W x H.
* Mass-spring model with bending springs, no NeoHookean; the elastic springs
  are integrated explicitly, so the stiffness is set from the stability rule
  ``k = stiffness_factor * m_node / dt^2`` with ``stiffness_factor`` = 0.85
  (k ~ 150 N/m at dt = 2 ms); ``springDampingStiffness`` 0.1,
  ``springDampingAllDirections`` 0, friction 0.8, collision margin = spacing/5,
  self-collision off by default (``self_collision``; the study measured a 15 %
  slow-down with it on).
* ``dt_s`` = 1 ms (the deformable world needs >= 480 Hz).
* **Tensile stiffness.** The stability rule ties the springs to the mesh and
  the step, ``k = 0.85 m_node / dt^2`` (proportional to spacing^2 / dt^2), and
  a real towel is nearly inextensible. At 3 cm and 2 ms (k = 152 N/m) the
  cloth stretched an edge next to a pinch 2.0-2.5x under the 10-15 N that a
  stiff arm exerts when it spreads a crumpled edge (measured on the teacher's
  demos of seeds 0 and 4), which the divergence check rightly refuses. At
  4 cm and 1 ms (k = 1.1 kN/m, 7x stiffer) the same demos stay below 1.5x and,
  pulled harder, the towel slips out of the fingers at the grip limit (42 N)
  first, as a real one would. The episode costs about the same (half the
  nodes, twice the steps).
* Floor: ``pybullet_data/plane.urdf``. (A ``GEOM_PLANE`` made with
  ``createCollisionShape`` makes a flat cloth bunch up on contact: measured
  here, a towel dropped 3 cm onto it piled up 16 cm high.)
* Grippers: floating hands (multibodies: in the deformable world PyBullet 3.2
  applies ``applyExternalForce`` twice per step to a maximal-coordinate body,
  measured here: a 10 N push gave twice the velocity 10 N / m dt predicts, and
  gravity compensation lifted the body; multibodies get it once) without collisions, with
  the Panda's Cartesian inertia (``gripper_mass_kg`` 6.5 kg), force limit
  (``max_force_N`` 50 N) and the Franka Hand's grip limit
  (``grip_force_limit_N`` 42 N) (:mod:`lfd.sim.robot`); grasping anchors the
  nearest cloth node (within 4 cm) and its neighbours with
  ``createSoftBodyAnchor``; release with ``removeConstraint`` (works in this
  world only). PyBullet's anchors have no force limit, so the grip limit is
  checked on the force the hand feels (``m a - F_applied``, filtered over
  10 ms): beyond it the cloth slips out of the fingers (the anchors are
  removed, ``slipped`` recorded). With the 0.1 kg hands of earlier versions
  an anchored hand ran away (15 m/s within 1.3 s at any damping); with the
  arm's mass it does not.
* ``mode="panda"``: the towel is crumpled exactly as in the floating mode;
  then the grippers are replaced by two Franka Pandas under Cartesian
  impedance through joint torques (:class:`lfd.sim.robot.PandaTaskSpace`),
  placed like a mobile robot parked in front of the towel: bases at
  x = c_x -+ (W/2 + ``panda_lateral_offset_m``) and ``panda_setback_m`` in
  front of the centroid c of the towel's rendered cloud (what the robot sees;
  not the node state), facing it, the same for both stages (the robot parks
  once). Issue 16: the former bases (x = c_x -+ W/2, 0.6 m in front for the
  straightening, 0.56 m for the folding) put the teacher's path at both ends
  of the Panda's fingers-down workspace, an annulus about 0.3-0.8 m from the
  base at table height: the corners of a yawed towel near the base, the lay's
  end at its far rim; 39 of 45 test cells' warped plans left it. The 0.3 m
  lateral offset moves the near corners out of the inner hole and lets the
  bases come 0.18 m closer. Both values are chosen on the training
  demonstrations only (seed 0's five demos per stage), on the largest
  distance of the joint-space IK (:func:`lfd.sim.joint_execution.joint_trajectory`)
  from the teacher's plans over a grid of setbacks 0.40-0.60 m and offsets
  0-0.40 m: every point of setbacks 0.40-0.45 m x offsets 0.25-0.35 m reaches
  both stages' plans within 0.72 cm (the smoothing's floor on the fast reach);
  the old placement 0.69 / 13.7 cm (straighten / fold); setback 0.5 m with
  offset 0.35 m 0.81 / 17 cm; we take the region's middle, 0.42 m and 0.3 m.
  Parking for the plan (:meth:`TowelWorld.park_for_plan`, called by
  :func:`lfd.sim.deformable.run_episode` and ``synthesize`` before the arms
  move): like a mobile manipulator that places its base for the trajectory it
  is about to execute, the robot keeps this placement when the plan lies
  within its reach and otherwise drives both bases by the smallest shift
  (``PARK_SHIFTS_M``: up to 0.15 m towards or away from the towel, and 0.1 m
  wider or narrower) after which the per-step IK reaches every target within
  ``park_tol_m`` (1 cm). Nothing privileged: it looks at the plan only.
  Measured on the first rerun with the fixed placement (33 of 90
  towel_flatten stage-cells refused): TPS-RPM puts the warped lay's end
  0.22-0.35 m beyond the test cloud's centroid where the demos had it at
  0.18-0.23 m, which the per-step IK missed by 2.1-2.4 cm; and the warped
  mean trajectories jump at 1.2-2 m/s in places, which the smoothed joint
  trajectory follows with a lag of up to 11 cm (no longer a refusal, see
  :func:`lfd.sim.joint_execution.joint_trajectory`, ``smoothed_tol_m``). A pinch anchors the cloth nodes to the fingertip-centre link. Measured
  here: anchors to that link hold and ``removeConstraint`` releases them in
  the deformable world (the reference notes found anchors to multibody links
  failing only in the default world). The arms' links do not collide with
  the cloth.

Crumpling (seeded): a towel a person would straighten by its corners. Issue 16:
the former crumple (the towel dropped 0.5 m onto a 4 cm sphere, any yaw) balled
it into a heap whose corners the cloud rarely showed, so no registration of the
cloud could find them and the teacher's privileged corners were invisible to
the learner. Now the flat towel is dropped from ``drop_height_m`` (3 cm, a towel
laid down, not thrown) onto ``n_bumps_min``..``n_bumps_max`` (3-4) static
spheres of radius ``bump_radius_m`` (6 cm) whose tops stand ``bump_height_m``
(10 cm) x U(0.75, 1.25) above the floor (the height of the folds a towel keeps
when it is dropped on a table and pushed together: a few cm to ~10 cm), under
seeded points of the towel's inner ``bump_region`` (45 %) of its half-width and
half-height. The cloth drapes over them for ``drape_s``, the spheres are removed
and it settles for ``settle_s`` into a few ridges and fold-overs. Physical
reason for the inner region: a fold collapsing from a bump of height h throws
cloth sideways by up to about h, so bumps at most 0.45 W/2 (15 cm at 68 cm)
from the middle, plus their radius and height, keep the fold-overs off the
corners, which land flat on the table and stay on top (measured: at 60 % and
12 cm, 4 of 15 scenes had a corner covered or tucked by 2-7 cm; at 45 %, 10 cm,
3-4 bumps none of the checked ones). The
towel's yaw is U(-``yaw_max_rad``, +``yaw_max_rad``) = +-30 deg (0.52 rad) about
the robot-facing pose (row 0, a long edge, towards the robot at -y): a towel
left in front of a person is roughly square to them, and within +-30 deg the
near long edge is still the nearer of the two (its corners' mean y is the
smaller one), so the demonstrator's choice of corners is unambiguous.
Measured: coverage 0.68-0.76 on seeds 0-4 at 68 x 42 cm (0.68-0.75 on the five
synth demo seeds of seed 0, 0.65-0.77 at 90 x 42 cm), ridges up to ~15 cm high,
corners 34-42 cm apart at the closest pair; every corner node on top of the
cloth in the top-down cloud on seeds 0-4 of all three sizes
(``tests/test_towel_scenes.py``).
(``resetMeshData`` must not be used to crumple: it re-bases the rest shape.)

Stages: ``straighten`` (stage 1, from the crumpled heap) and ``fold``
(stage 2, from a flat towel at a seeded pose; the teacher folds the near long
edge onto the far one). Metrics: ``fold_error_m`` = mean top-down distance
between mirrored node pairs across the middle row (0 for a perfect fold);
``coverage`` = top-down rasterised area of the mesh triangles on a
5 mm grid (folded layers counted once) / (W H). A flat towel gives 1.0.
Divergence: NaN nodes, nodes faster than 20 m/s or an edge stretched more
than ``max_stretch_ratio`` (2.0) raise ``SimulationDiverged``.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import tempfile

import numpy as np
import pybullet as p
import pybullet_data

from lfd.sim.params import TOWEL_DEFAULTS, TOWEL_RANGES, TOWEL_TEACHER_DEFAULTS, TOWEL_TEACHER_RANGES  # noqa: F401
from lfd.sim.pybullet_util import Camera, SimulationDiverged, connect, min_jerk, render_cloud, smooth_noise
from lfd.sim.robot import FloatingGrippers, critical_damping
from lfd.sim.world import ControllerPlan, World, check_params, check_ranges, demo_schema

log = logging.getLogger(__name__)

__all__ = ["TOWEL_DEFAULTS", "TOWEL_TEACHER_DEFAULTS", "TowelWorld", "towel_teacher_plan", "towel_fold_plan",
           "towel_straighten_plan", "fold_error", "coverage_raster",
           "grid_mesh", "TOWEL_SCHEMA", "TOWEL_RANGES", "TOWEL_TEACHER_RANGES"]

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
        grid[mn[1]:mx[1], mn[0]:mx[0]] |= inside
    return float(grid.sum() * cell_m**2 / area_m2)


def fold_error(nodes: np.ndarray, nx: int, ny: int) -> float:
    """Fold quality of stage 2: mean top-down distance (m) between each node of the
    first half of the rows and its mirror node across the middle row (0 for a
    perfect fold of the long edge onto the opposite long edge)."""
    P = np.asarray(nodes, float).reshape(ny, nx, 3)[..., :2]
    h = ny // 2
    return float(np.linalg.norm(P[:h] - P[::-1][:h], axis=-1).mean())


class TowelWorld(World):
    """A towel (deformable-world mass-spring cloth) on the floor with two floating grippers or two Pandas."""

    kind = "towel"
    check_every = 10

    def __init__(self, params: dict | None = None, seed: int = 0, stage: str = "straighten"):
        self.params = prm = check_params(params, TOWEL_DEFAULTS, "towel world")
        check_ranges(prm, TOWEL_RANGES)
        n_nodes = (round(prm["width_m"] / prm["spacing_m"]) + 1) * (round(prm["height_m"] / prm["spacing_m"]) + 1)
        if n_nodes > 8000:
            raise ValueError(f"task.params.spacing_m={prm['spacing_m']} gives a {n_nodes}-node cloth (PyBullet's soft "
                             "bodies need < 8000): use a coarser spacing_m")
        if prm["n_bumps_min"] > prm["n_bumps_max"]:
            raise ValueError(f"task.params.n_bumps_min={prm['n_bumps_min']} exceeds n_bumps_max={prm['n_bumps_max']}")
        if stage not in ("straighten", "fold"):
            raise ValueError(f"towel stage must be 'straighten' or 'fold', got {stage!r}")
        self.stage = stage
        if stage == "fold":  # stage 2 starts from the straightened (flat) towel, seeded pose
            prm = dict(prm, crumple=False)
        if prm["mode"] not in ("floating", "panda"):
            raise ValueError(f"towel mode must be 'floating' or 'panda', got {prm['mode']!r}")
        self.seed = int(seed)
        self.rng = rng = np.random.default_rng(self.seed)
        self.dt = float(prm["dt_s"])
        self.W, self.H = float(prm["width_m"]), float(prm["height_m"])
        self.cid = cid = connect(self.dt, prm["solver_iterations"], deformable=True)
        p.setPhysicsEngineParameter(sparseSdfVoxelSize=0.25, physicsClientId=cid)
        # a GEOM_PLANE made with createCollisionShape lets cloth crumple up on contact (measured
        # here: a flat towel dropped 3 cm bunches up to 16 cm); pybullet_data's plane.urdf does not
        self.floor = p.loadURDF(pybullet_data.getDataPath() + "/plane.urdf", physicsClientId=cid)
        p.changeDynamics(self.floor, -1, lateralFriction=prm["friction"], physicsClientId=cid)
        V, F, self.nx, self.ny = grid_mesh(self.W, self.H, prm["spacing_m"])
        self.tris = F
        self.rest_nodes = V
        e = np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
        self.edges = np.unique(np.sort(e, axis=1), axis=0)
        self.rest_len = np.linalg.norm(V[self.edges[:, 0]] - V[self.edges[:, 1]], axis=1)
        self.rest_edge = prm["spacing_m"]
        self.mass = prm["areal_density_kg_m2"] * self.W * self.H
        m_node = self.mass / len(V)
        self.k = prm["stiffness_factor"] * m_node / self.dt**2
        self._tmp = tempfile.mkdtemp(prefix="lfd_towel_")
        obj = os.path.join(self._tmp, "towel.obj")
        _write_obj(obj, V, F)
        if prm["crumple"]:
            # seeded crumple (see the module docstring): yaw facing the robot side within
            # +-yaw_max_rad, a few low bumps under the towel's inner region, dropped from a low height
            yaw = rng.uniform(-prm["yaw_max_rad"], prm["yaw_max_rad"])
            n_b = int(rng.integers(prm["n_bumps_min"], prm["n_bumps_max"] + 1))
            c, s = math.cos(yaw), math.sin(yaw)
            Rz = np.array([[c, -s], [s, c]])
            inner = prm["bump_region"] * np.array([self.W / 2, self.H / 2])
            bumps = []
            for _ in range(n_b):
                xy = Rz @ rng.uniform(-inner, inner)
                top = prm["bump_height_m"] * rng.uniform(0.75, 1.25)
                bumps.append((float(xy[0]), float(xy[1]), float(top)))
            base = [0.0, 0.0, max(b[2] for b in bumps) + prm["drop_height_m"]]
            orn = p.getQuaternionFromEuler([0, 0, yaw])
        else:
            jit = stage == "fold"
            off = rng.uniform(-0.03, 0.03, 2) if jit else np.zeros(2)
            base = [float(off[0]), float(off[1]), 0.005]
            orn = p.getQuaternionFromEuler([0, 0, rng.uniform(-0.15, 0.15) if jit else 0.0])
        self.towel = p.loadSoftBody(
            obj, basePosition=base, baseOrientation=orn, scale=1.0, mass=self.mass, useNeoHookean=0,
            useBendingSprings=1, useMassSpring=1, springElasticStiffness=self.k,
            springDampingStiffness=prm["damping_stiffness"], springDampingAllDirections=0,
            useSelfCollision=int(bool(prm["self_collision"])), frictionCoeff=prm["friction"], useFaceContact=1,
            collisionMargin=prm["spacing_m"] / 5, physicsClientId=cid)
        p.changeVisualShape(self.towel, -1, rgbaColor=[0.2, 0.5, 0.9, 1], flags=0, physicsClientId=cid)
        self._check_node_order(V, base, orn)
        self.anchors: list[list[int]] = [[], []]
        start = np.array([[-self.W / 2, -self.H / 2 - 0.1, 0.3], [self.W / 2, -self.H / 2 - 0.1, 0.3]])
        self.robot = FloatingGrippers(cid, start, self.dt, mass_kg=prm["gripper_mass_kg"], collide=False,
                                      maximal=False, half_extents_m=(0.015, 0.015, 0.015),
                                      max_force_N=prm["max_force_N"], grip_force_limit_N=prm["grip_force_limit_N"])
        self._ee_link = -1
        if prm["crumple"]:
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
        else:
            self.settle(0.2)
        if prm["mode"] == "panda":
            self._mount_pandas()

    #: Base shifts (towards the towel along +y, outwards along x per arm), m, the parked robot may
    #: drive by to reach its plan (:meth:`park_for_plan`), nearest first.
    PARK_SHIFTS_M = tuple(sorted(((dy, dx) for dy in (0.0, 0.05, -0.05, 0.1, -0.1, 0.15, -0.15)
                                  for dx in (0.0, -0.1, 0.1)), key=lambda s: (abs(s[0]) + abs(s[1]), -s[0], s[1])))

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
        bases = np.c_[c + side + out * (prm["panda_lateral_offset_m"] + dx) - [0.0, prm["panda_setback_m"] - dy],
                      np.zeros(2)]  # x = c_x -+ (W/2 + offset + dx), y = c_y - (setback - dy)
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
            move[:, 1] = -(dy - cur[0])          # the bases move +dy: the path moves -dy in their frames
            move[:, 0] = -(dx - cur[1]) * out    # the bases move outwards: the path moves inwards
            _, info = joint_trajectory(arms, pos_m + move, quat, t, q0, tol_m=10.0, smooth_s=0.0,
                                       return_info=True)
            err = info["max_fk_error_m"]
            if best is None or err < best[0]:
                best = (err, dy, dx)
            if err <= park_tol_m:
                break
        err, dy, dx = best
        if (dy, dx) != tuple(cur):
            self._mount_pandas((dy, dx))
            log.info("towel: arms parked %+.2f m towards the towel, %+.2f m outwards, for the plan (IK miss %.1f cm)",
                     dy, dx, 100 * err)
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

    def corner_indices(self) -> tuple[int, int, int, int]:
        """Node indices of the corners (row 0 left, row 0 right, last row left, last row right)."""
        nx, ny = self.nx, self.ny
        return 0, nx - 1, (ny - 1) * nx, ny * nx - 1

    # -- World hooks ---------------------------------------------------------------------
    def grasp(self, arm: int) -> bool:
        """Pinch: anchor the nearest node (within 4 cm) and its rest-mesh neighbours (a ~3 cm pinch)."""
        pos, _ = self.robot.ee_pose()
        nd = self.nodes()
        d = np.linalg.norm(nd - pos[arm], axis=1)
        k = int(np.argmin(d))
        if d[k] > 0.04:
            return False
        rest_d = np.linalg.norm(self.rest_nodes - self.rest_nodes[k], axis=1)
        for j in np.nonzero(rest_d <= 1.01 * self.rest_edge)[0]:
            a = p.createSoftBodyAnchor(self.towel, int(j), self.robot.ids[arm], self._ee_link,
                                       physicsClientId=self.cid)
            self.anchors[arm].append(a)
        self.robot.hold_anchors(arm)
        return True

    def release(self, arm: int) -> None:
        for a in self.anchors[arm]:
            p.removeConstraint(a, physicsClientId=self.cid)
        self.anchors[arm] = []
        self.robot.release(arm)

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
        return (f"{what} with dt={self.dt} s, spring k={self.k:.4g} N/m, node mass={m_node * 1e3:.3g} g "
                f"(k*dt^2/m={self.k * self.dt ** 2 / m_node:.3g}, must stay <= ~0.85), max gripper "
                f"Kp={self.robot._Kp_max:.4g} N/m: lower stiffness_factor or dt_s, raise areal_density_kg_m2, "
                "or lower the gripper gains/forces")

    def metrics(self) -> dict[str, float]:
        nd = self.nodes()
        return {
            "coverage": coverage_raster(nd, self.tris, self.W * self.H),
            "height_max_m": float(nd[:, 2].max()),
            "fold_error_m": fold_error(nd, self.nx, self.ny),
            **self.outcomes(),
        }

    def camera(self) -> Camera:
        nd = self.nodes()
        ctr = (nd.min(0) + nd.max(0)) / 2
        return Camera(eye=(ctr[0], ctr[1] - 1e-3, 1.2), target=(ctr[0], ctr[1], 0.0), up=(0, 1, 0),
                      width=self.params["image_width"], height=self.params["image_height"])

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


def towel_teacher_plan(world: TowelWorld, seed: int, params: dict | None = None,
                       sample_dt: float = 0.01) -> ControllerPlan:
    """Scripted demonstrator for the world's stage (``straighten`` or ``fold``)."""
    if world.stage == "fold":
        return towel_fold_plan(world, seed, params, sample_dt)
    return towel_straighten_plan(world, seed, params, sample_dt)


def towel_fold_plan(world: TowelWorld, seed: int, params: dict | None = None,
                    sample_dt: float = 0.01) -> ControllerPlan:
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
    return ControllerPlan(t, pos, vel, force, Kp, Kv, grip, stage,
                          meta={"teacher": "towel_fold", "speed": sp, "stretch_force_N": fmag.tolist()})


def towel_straighten_plan(world: TowelWorld, seed: int, params: dict | None = None,
                          sample_dt: float = 0.01) -> ControllerPlan:
    """Scripted straightening demonstrator (stage 1 of the towel task).

    One plan for every demo, as a person standing at the robot's side would
    do it. Stage 0 (reach, position-driven): move to the two corners of the
    near long edge (:func:`near_edge_corners`: the long edge nearer the robot,
    left corner for the left hand; the demonstrator sees them, here read from
    the node state) and close. At test time nothing privileged is used: the
    grasp points are the warped demos' positions and ``TowelWorld.grasp``
    pinches the cloth node nearest the gripper (within 4 cm), as the
    fingers would. Stage 1 (lift, force-driven in x): lift
    the edge to H + ``lift_clearance_m`` while spreading it to ``spread_fraction`` W
    with a soft spring along the edge and an outward stretching force, and
    hold it for ``hang_s``, above the heap's near half (heap centroid - 0.45 H
    in y); the spread axis is the robot's left-right axis x in every demo (not
    the corners' axis, which varies with the heap). Stage 2 (lay), as a person
    lays a towel out: lower the hanging towel until its lower edge rests on
    the table (edge at height H, the first ``lay_touch_fraction`` of
    ``lay_s``), then draw the held edge away from the robot by 0.9 H (+y) while
    lowering it to ``lay_height_m``, so the cloth is laid out behind it across
    the heap's place. Stage 3 (release): open and hold.

    The same plan in both modes (``mode="panda"``: the left arm takes the left
    corner; the lay ends 0.45 H beyond the heap centroid, inside the arms'
    reach at ``panda_setback_m``). Issue 16: the former lay moved
    the edge diagonally from the lift pose above the centroid (lowering and
    moving at once; floating hands +y, the Pandas towards their bases, -y); on
    the new scenes the hanging towel swung and landed folded: coverage fell in
    2 (floating) and 3 (Pandas) of the 5 seed-0 demos, means 0.72 -> 0.75 for
    both. With this lay (measured, seed 0): floating 0.72 -> 0.79, every demo
    gains 0.04-0.14; Pandas (under task-space control at the former placement)
    0.72 -> 0.71, two demos lose; Pandas replayed in joint space at the
    current placement 0.72 -> 0.80, no demo loses (0.73 -> 0.73 the least,
    0.68 -> 0.85 the most); the 25 demos of the studies reach 0.815 +- 0.07.
    ``lay_touch_fraction``
    (0.25) is chosen, not tuned: a quarter of ``lay_s`` for the 8 cm drop onto
    the table. The position-driven spring is the robot's default stiffness
    ``default_Kp_N_m`` in both modes.
    """
    tp = check_params(params, TOWEL_TEACHER_DEFAULTS, "towel teacher")
    rng = np.random.default_rng(30_000 + int(seed))
    sp = 1.0 + rng.uniform(-tp["speed_jitter"], tp["speed_jitter"])
    tr, tl, ty, trel = (tp["reach_s"] * sp, tp["lift_s"] * sp + tp["hang_s"], tp["lay_s"] * sp, tp["release_s"])
    lift_h = world.H + tp["lift_clearance_m"]
    T = tr + tl + ty + trel
    t = np.arange(0.0, T + 1e-9, sample_dt)
    nd = world.nodes()
    grasp_idx = near_edge_corners(world)
    corners = nd[list(grasp_idx)]
    heap = nd.mean(0)
    mid = np.r_[heap[:2], 0.0]
    # one plan for every demo and both robots, as a person facing the towel would do it: spread
    # the lifted edge along the robot's left-right axis (x), lay it out away from the robot (+y)
    ax = np.array([1.0, 0.0, 0.0])
    lay_dir = np.array([0.0, 1.0, 0.0])
    half = 0.5 * tp["spread_fraction"] * world.W
    lay_off = lay_dir * 0.9 * world.H
    mid = mid - 0.5 * lay_off  # lift over the heap's near half, lay it out across the heap
    lift = [mid - ax * half + [0, 0, lift_h], mid + ax * half + [0, 0, lift_h]]
    lay = [lift[k] + lay_off + [0, 0, tp["lay_height_m"] - lift_h] for k in range(2)]
    start, _ = world.robot.ee_pose()
    pos = np.empty((t.size, 2, 3))
    for k in range(2):
        a = min_jerk(t, 0, tr, start[k], corners[k] + [0, 0, 0.005])
        b = min_jerk(t, tr + 0.05, tr + tl - tp["hang_s"], corners[k] + [0, 0, 0.005], lift[k])
        # lay as a person does: lower the hanging towel until its lower edge rests on the table
        # (its hanging length is H: down to height H), then draw the edge along lay_dir while
        # lowering it, so the cloth is laid out behind the edge instead of swinging
        touch = lift[k] + [0, 0, world.H - lift_h]
        t_touch = tr + tl + ty * tp["lay_touch_fraction"]
        c = np.where((t <= t_touch)[:, None], min_jerk(t, tr + tl, t_touch, lift[k], touch),
                     min_jerk(t, t_touch, tr + tl + ty, touch, lay[k]))
        pos[:, k] = np.where((t <= tr)[:, None], a, np.where((t <= tr + tl)[:, None], b, c))
        pos[:, k] += smooth_noise(rng, t, 3, tp["noise_m"]) * ((t > tr + 0.2) & (t < tr + tl + ty))[:, None]
    vel = np.gradient(pos, t, axis=0)
    m = world.robot.mass
    s_spread = np.clip((t - tr - 0.1) / 0.4, 0, 1) * (t < tr + tl + ty)
    # stiffness along the spread axis drops (force-driven); other axes stay stiff
    P_ax = np.outer(ax, ax)
    kg = _grasp_kp(world, tp)
    kax = kg + (tp["spread_Kp_N_m"] - kg) * s_spread
    Kp = (kg * (np.eye(3) - P_ax))[None] + kax[:, None, None] * P_ax[None]
    Kv = np.repeat(_damping(Kp, m, world)[:, None], 2, axis=1)
    Kp = np.repeat(Kp[:, None], 2, axis=1)
    fmag = tp["stretch_force_N"] * (1 + rng.uniform(-tp["force_jitter"], tp["force_jitter"], 2))
    force = np.zeros((t.size, 2, 3))
    force[:, 0] = -(fmag[0] * s_spread)[:, None] * ax
    force[:, 1] = (fmag[1] * s_spread)[:, None] * ax
    grip = ((t >= tr) & (t < tr + tl + ty)).astype(int)[:, None] * np.ones((1, 2), int)
    stage = np.searchsorted(np.array([tr, tr + tl, tr + tl + ty]), t, side="right")
    return ControllerPlan(t, pos, vel, force, Kp, Kv, grip, stage,
                          meta={"teacher": "towel_straighten", "speed": sp, "stretch_force_N": fmag.tolist(),
                                "grasp_nodes": [int(i) for i in grasp_idx], "grasp_points_m": corners.tolist(),
                                "heap_centroid_m": heap.tolist()})


def near_edge_corners(world: TowelWorld) -> tuple[int, int]:
    """The two corners a person facing the towel from the robot's side (-y) takes: those of the near
    long edge (of the two long edges, rows 0 and ny-1, the one whose corners' mean y is smaller), left
    corner (smaller x) first, for the left hand. Privileged node state: the demonstrator's eyes."""
    nd = world.nodes()
    c0, c1, c2, c3 = world.corner_indices()
    pair = (c0, c1) if nd[[c0, c1], 1].mean() <= nd[[c2, c3], 1].mean() else (c2, c3)
    return pair if nd[pair[0], 0] <= nd[pair[1], 0] else (pair[1], pair[0])
