"""Pipe world: the rope of :mod:`lfd.sim.rope` wrapped once, loosely, round a fixed horizontal pipe.

The task (paper 001, Sec. VII, Fig. 6) is to pull the rope taut so that it
stays on the pipe. The rope model, time step, grippers and divergence checks
are those of :class:`lfd.sim.rope.RopeWorld`.

Scene
-----
* A static horizontal pipe along y, radius ``pipe_radius_m`` = 2 cm (the
  reference study's pipe), axis at height ``pipe_height_m`` = 0.12 m above the
  table, friction = the rope's.
* Initial state (the state after wrapping): the middle of the rope forms one
  loose helical turn of radius ``wrap_radius_m`` (10 cm, seeded +-10 %) and
  pitch ``wrap_pitch_m`` (3 cm) round the pipe; both legs drop from the
  bottom of the turn to the table (3 cm along +x) and then run straight
  outward along +x, diverging in y: each leg at ``leg_angle_rad`` (30 degrees)
  from +x, the first node's leg towards -y, the last node's towards +y, so
  the two ends lie far enough apart for two Franka Hands (below). The rope is
  dropped and settles: the turn hangs from the top of the pipe with its slack
  lying on the table.
* Two hands on the ends. With the fingers pointing down
  (:class:`lfd.sim.robot.PandaTaskSpace`'s ``quat_des``, a half turn about x)
  the Franka Hand's fingers open along the world's y axis, whatever the base's
  yaw, and the hand with its fingers spans :data:`lfd.sim.params.PIPE_HAND_SPAN_Y_M`
  = 0.213 m along y and 0.071 m along x (the bounding box of ``pybullet_data``'s
  ``panda.urdf`` collision meshes, measured). Two hands holding ends at the
  same x therefore need the ends more than 0.213 m apart in y: legs side by
  side (``leg_angle_rad`` = 0, ``wrap_pitch_m`` = 3 cm apart) cannot both be
  held. A scene whose ends lie closer than 0.213 m plus
  :data:`lfd.sim.params.PIPE_HAND_CLEARANCE_M` (5 cm) is refused in panda mode.
  The studies' ropes put their ends 0.30-0.34 m (1.3 m rope) and 0.45-0.50 m
  (1.6 m) apart, the turn's radius being seeded: 8-13 cm and 23-28 cm between
  the two hands' meshes (seeds 0-4, ``tests/test_pipe_scene.py``). The tails
  are straight (the last six segments bend by less than 1 degree after the
  settle), so the teacher's pull direction (the end from the 4th node from it,
  :func:`lfd.sim.rope.rope_teacher_plan`) is the leg's own, 28.5-31 degrees
  off +x: pulling, the hands move further apart.
* The Pandas park beside the legs (:meth:`PipeWorld.panda_bases`), each on
  the outer side of its own leg, so neither arm reaches over the other leg.

Metrics (:func:`pipe_metrics`)
------------------------------
* ``wraps``: winding of the rope centre-line round the pipe axis, in turns;
  ``on_pipe`` if >= 0.75.
* ``slack_m``: mean, over 36 angular sectors of the pipe circumference, of
  the clearance between the pipe and the closest rope point in that sector:
  ~0 when the rope is pulled snug all round; ``inf`` off the pipe. The
  settled scene (the turn draped over the top of the pipe, its slack hanging
  to the table) reads 0.9-1.4 cm, and so does the rope pulled taut with both
  legs leaving towards +x (the sectors between the two legs stay open;
  measured, seeds 0-1, 1.3 m).
* ``contact_fraction``: sectors where the rope touches the pipe (<= 5 mm).
* ``tension_N``: grasp-constraint force averaged over both grippers.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from lfd.sim.params import PIPE_DEFAULTS, PIPE_RANGES, PIPE_TEACHER_DEFAULTS
from lfd.sim.pybullet_util import render_cloud
from lfd.sim.rope import RopeWorld, resample_polyline, rope_teacher_plan
from lfd.sim.world import demo_schema

__all__ = [
    "PIPE_DEFAULTS",
    "PIPE_TEACHER_DEFAULTS",
    "PipeWorld",
    "pipe_teacher_plan",
    "pipe_metrics",
    "PIPE_SCHEMA",
    "PIPE_RANGES",
]

PIPE_SCHEMA = demo_schema("pipe", "(rope only)")


def pipe_metrics(
    nodes: np.ndarray,
    axis_xz: np.ndarray,
    pipe_radius_m: float,
    rope_radius_m: float,
    tension_N: float = 0.0,
    n_bins: int = 36,
    contact_tol_m: float = 0.005,
) -> dict[str, float]:
    """Wrap, slack and tension of a rope round a pipe along y through ``axis_xz`` (x, z).

    Seen along the pipe axis, the circumference is split into ``n_bins``
    angular sectors; in each sector the clearance is that of the rope point
    (centre-line resampled at 2 mm) closest to the pipe surface. ``slack_m``
    is the mean sector clearance (~0 for a rope pulled snug all round),
    ``contact_fraction`` the fraction of sectors with clearance below
    ``contact_tol_m``, ``wraps`` the winding of the centre-line round the
    axis in turns; ``on_pipe`` if ``wraps >= 0.75``.
    """
    nd = resample_polyline(np.asarray(nodes, float), 0.002)
    rel = nd[:, [0, 2]] - np.asarray(axis_xz, float)
    ang = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    wraps = float((ang.max() - ang.min()) / (2 * math.pi))
    clear = np.linalg.norm(rel, axis=1) - pipe_radius_m - rope_radius_m
    b = ((np.mod(ang, 2 * math.pi)) / (2 * math.pi) * n_bins).astype(int) % n_bins
    sector = np.full(n_bins, np.inf)
    np.minimum.at(sector, b, clear)
    sector = np.maximum(sector, 0.0)
    finite = np.isfinite(sector)
    return {
        "wraps": wraps,
        "on_pipe": float(wraps >= 0.75),
        "slack_m": float(sector[finite].mean()) if wraps >= 0.75 else math.inf,
        "contact_fraction": float(np.mean(sector <= contact_tol_m)),
        "tension_N": float(tension_N),
    }


class PipeWorld(RopeWorld):
    """Rope wrapped once round a fixed horizontal pipe, both legs on the table, outward along +x and apart in y."""

    kind = "pipe"
    defaults = PIPE_DEFAULTS
    ranges = PIPE_RANGES

    def _build_static(self) -> None:
        prm, cid = self.params, self.cid
        rp, L = prm["pipe_radius_m"], prm["pipe_length_m"]
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=rp, height=L, physicsClientId=cid)
        vis = p.createVisualShape(
            p.GEOM_CYLINDER, radius=rp, length=L, rgbaColor=[0.6, 0.6, 0.6, 1], physicsClientId=cid
        )
        q = p.getQuaternionFromEuler([math.pi / 2, 0, 0])  # cylinder axis z -> y
        self.pipe = p.createMultiBody(0, col, vis, [0, 0, prm["pipe_height_m"]], q, physicsClientId=cid)
        p.changeDynamics(self.pipe, -1, lateralFriction=prm["friction"], physicsClientId=cid)

    def panda_bases(self, start: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """Where the two Pandas park: each beside its own leg, reaching the leg's end and the teacher's pull.

        The placement of :meth:`lfd.sim.rope.RopeWorld.panda_bases` (the PR2 of paper 001 drives its
        base to the task; read that method for the reach of the arms and the annulus), applied to the
        pipe's legs. From the rendered cloud of the rope (every pixel; :meth:`camera`), before any
        plan, so the placement is the same for every method and is computed the same way on the
        demonstration and the test scenes:

        * **the ends** ``E_k``: on either side (y) of the pipe's centre, the cloud point farthest
          from it in the table plane (the turn lies within ``wrap_radius_m`` of it, the legs' ends
          0.3-0.5 m away); arm ``k`` takes the end under its start pose ``start[k]``;
        * **the pull direction** ``o_k``: from the centroid of the cloud within
          :attr:`TAIL_WINDOW_M` (6 cm) of ``E_k`` to ``E_k`` (the straight tail), in the table plane,
          as the teacher's (the end from the 4th node from it);
        * **the hand's travel** ``s`` along ``o_k``: the farthest the teacher's pull aims,
          ``pull_distance_m (1 + stop_jitter)`` = 0.35 m x 1.15 = 0.40 m
          (:data:`lfd.sim.params.PIPE_TEACHER_DEFAULTS`; its ``lift_m`` of 0.1 m keeps the hand
          inside the 0.006-0.12 m of height at which the annulus was measured). Pulling the seeded
          turn (radius 9-11 cm) snug round the pipe (2 cm, rope 5 mm) takes up
          ``2 pi (R - r_pipe - r)`` = 0.41-0.53 m of rope, 0.21-0.27 m per hand, so 0.40 m covers the
          tightening with the turn's slack to spare.

        Each base stands on the perpendicular bisector of its hand's path ``[E_k, E_k + s o_k]`` at
        the distance ``h = (A^2 - s^2/4) / (2 A)``, ``A = r_in + r_out``, that centres the path in the
        fingers-down annulus :data:`lfd.sim.params.PANDA_DOWN_REACH_M` = 0.27-0.80 m (margin
        ``m = h - r_in`` = 0.25 m at both the path's middle and its ends), on the side of the leg
        away from the other end (the outer side: the arm does not reach over the other leg or
        towards the pipe), facing the path's middle. On the studies' scenes the bases stand
        1.39-1.59 m apart, and the task lies 0.49-0.60 m from them (seeds 0-4 at 1.3 and 1.6 m).

        Parameters
        ----------
        start : ndarray, shape (2, 3)
            The hands' start positions, m (above the rope ends).

        Returns
        -------
        bases : ndarray, shape (2, 3)
            Base positions on the table plane, m.
        yaws : ndarray, shape (2,)
            Base yaws, rad.
        info : dict
            ``ends_m`` (2, 3) and ``pull_dirs`` (2, 3) as seen, ``hand_travel_m`` (``s``),
            ``setback_m`` (``h``), ``reach_margin_m`` (``m``), ``end_separation_m`` (the ends'
            distance along the hands' finger axis y), ``base_separation_m``.

        Raises
        ------
        ValueError
            If the cloud shows no rope on one side of the pipe, or the bases would stand less than
            :data:`lfd.sim.params.PIPE_MIN_BASE_SEPARATION_M` apart.
        """
        from lfd.sim.params import PIPE_MIN_BASE_SEPARATION_M

        pts = render_cloud(self.cid, self.camera(), self.segments, voxel_m=None)
        ends = self._ends_under_starts(self._leg_ends(pts), start)
        o = self._pull_dirs(pts, ends)
        s = PIPE_TEACHER_DEFAULTS["pull_distance_m"] * (1.0 + PIPE_TEACHER_DEFAULTS["stop_jitter"])
        h, margin = self._setback(s)
        # each base on the outer side of its leg, away from the other end
        bases, yaws = self._bases_beside(ends, o, s, h, ends[:, :2] - ends[::-1, :2])
        sep = float(np.linalg.norm(bases[1, :2] - bases[0, :2]))
        if sep < PIPE_MIN_BASE_SEPARATION_M:
            raise ValueError(
                f"the pipe world's Pandas would stand {sep:.2f} m apart (< {PIPE_MIN_BASE_SEPARATION_M} m): their "
                f"links would overlap; lay the legs further apart (leg_angle_rad, now {self.params['leg_angle_rad']}) "
                "or use mode: floating"
            )
        info = {
            "ends_m": ends,
            "pull_dirs": o,
            "hand_travel_m": s,
            "setback_m": h,
            "reach_margin_m": margin,
            "end_separation_m": float(abs(ends[1, 1] - ends[0, 1])),
            "base_separation_m": sep,
        }
        return bases, yaws, info

    @staticmethod
    def _leg_ends(pts: np.ndarray) -> np.ndarray:
        """The legs' ends (2, 3) m in the cloud ``pts`` (N, 3): on either side (y < 0, y >= 0) of the pipe's
        centre (the table plane's origin), the point farthest from it in that plane."""
        rel = pts[:, :2]  # the pipe's centre is the origin of the table plane
        ends = np.zeros((2, 3))
        for k, side in enumerate((rel[:, 1] < 0.0, rel[:, 1] >= 0.0)):
            if not np.any(side):
                raise ValueError(
                    "the pipe world's cloud shows no rope on one side of the pipe: the legs must "
                    "lie on either side of it (leg_angle_rad > 0)"
                )
            i = np.flatnonzero(side)[int(np.argmax(np.linalg.norm(rel[side], axis=1)))]
            ends[k] = pts[i]
        return ends

    def _initial_nodes(self):
        """The wrapped rope (see *Scene*): one loose turn, two legs dropping to the table and diverging."""
        from lfd.sim.params import PIPE_HAND_CLEARANCE_M, PIPE_HAND_SPAN_Y_M

        prm, rng = self.params, self.rng
        h = prm["pipe_height_m"]
        R = prm["wrap_radius_m"] * rng.uniform(0.9, 1.1)
        pitch = prm["wrap_pitch_m"]
        th = np.linspace(-math.pi / 2, 1.5 * math.pi, 200)
        helix = np.c_[R * np.cos(th), pitch * (th + math.pi / 2) / (2 * math.pi) - pitch / 2, h + R * np.sin(th)]
        z0 = self.r + 0.002
        drop = h - R - z0
        k = np.linspace(0, 1, 30)[:, None]
        lo_in = (helix[0] + k * np.array([0.03, 0, -drop]))[::-1]  # legs: down to the table
        lo_out = helix[-1] + k * np.array([0.03, 0, -drop])
        core = np.vstack([lo_in, helix[1:-1], lo_out])
        cur = np.linalg.norm(np.diff(core, axis=0), axis=1).sum()
        ext = (prm["length_m"] - cur) / 2
        if ext < 4 * self.L:
            raise ValueError(
                f"pipe rope length_m={prm['length_m']} is too short for a wrap of radius {R:.3f} m "
                f"round a pipe at {h} m; use a longer rope or a lower pipe"
            )
        a = float(prm["leg_angle_rad"])
        start = core[0] + ext * np.array([math.cos(a), -math.sin(a), 0.0])  # the first leg towards -y
        end = core[-1] + ext * np.array([math.cos(a), math.sin(a), 0.0])  # the last towards +y
        need = PIPE_HAND_SPAN_Y_M + PIPE_HAND_CLEARANCE_M
        if prm["mode"] == "panda" and end[1] - start[1] < need:
            raise ValueError(
                f"pipe rope length_m={prm['length_m']} with leg_angle_rad={a} puts its ends "
                f"{end[1] - start[1]:.3f} m apart, but two Franka Hands need {need:.3f} m "
                f"({PIPE_HAND_SPAN_Y_M} m each along their finger axis plus {PIPE_HAND_CLEARANCE_M} m): use a "
                "longer rope, a larger leg_angle_rad or mode: floating"
            )
        pts = np.vstack([start, core, end])
        nodes = resample_polyline(pts, self.L)
        nodes[:, 1] += smooth_noise_y(rng, len(nodes))
        return nodes

    def metrics(self) -> dict[str, float]:
        tension = float(np.mean(self._tension)) if self._tension else 0.0
        prm = self.params
        return {
            **pipe_metrics(self.nodes(), np.array([0.0, prm["pipe_height_m"]]), prm["pipe_radius_m"], self.r, tension),
            **self.outcomes(),
        }


def smooth_noise_y(rng, n):
    from lfd.sim.pybullet_util import smooth_noise

    return smooth_noise(rng, np.linspace(0, 1, n), 1, 0.002, max_freq_hz=2.0)[:, 0]


def pipe_teacher_plan(world: PipeWorld, seed: int, params: dict | None = None, sample_dt: float = 0.01):
    """Reach both rope ends (position-driven), pull them along the table (force-driven).

    Same structure as :func:`lfd.sim.rope.rope_teacher_plan` (stage 0 reach,
    stage 1 pull), with the pipe task's shorter pull distance.
    """
    from lfd.sim.params import check_params

    tp = check_params(params, PIPE_TEACHER_DEFAULTS, "pipe teacher")
    return rope_teacher_plan(world, seed, tp, sample_dt)
