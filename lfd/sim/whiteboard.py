"""Whiteboard world: seeded ink marks on a board, erased by an eraser pressed by a gripper.

Model (a rigid eraser on a rigid board, ink as a texture worn by an Archard-like law)
----------------------------------------------------------------
* Static board: a box whose top face is ``z = 0``, friction 0.4 (melamine on
  felt).
* Eraser: a rigid box of ``eraser_size_m`` = 12 x 5 x 3 cm and 0.1 kg rigidly
  held by a floating hand (:class:`lfd.sim.robot.FloatingGrippers` with
  ``collide=True``: the controlled body *is* the held eraser), friction 0.4;
  its long axis is along y. The body's mass is the eraser's plus the Panda's
  Cartesian inertia (``gripper_mass_kg`` 6.5 kg), its commanded force is
  limited to ``max_force_N`` (50 N) and the force it feels is checked against
  the grip limit ``grip_force_limit_N`` (42 N; :mod:`lfd.sim.robot`): beyond
  it the eraser would slip in the hand, which is recorded as ``slipped``.
* ``mode="panda"`` (the studies' default, ``conf/task/whiteboard.yaml``):
  the eraser (same box, mass and friction) is held by one Franka Panda (base
  35 cm in front of the board's near edge, facing it), driven by the teacher
  under Cartesian impedance through joint torques
  (:class:`lfd.sim.robot.PandaTaskSpace`) and by learned plans in joint space
  (:mod:`lfd.sim.joint_execution`, which adds the same payload support), fixed to the fingertip centre by a
  ``JOINT_FIXED`` constraint whose ``maxForce`` is the grip limit (beyond it
  the eraser slips out and falls: ``slipped``), so the controlled point is
  again the eraser's centre. The arm's gravity compensation includes the
  eraser as its payload (like a Franka's configured end-effector load), and
  the sensed force, estimated from the joint torques with the arm's own
  dynamics taken out (:meth:`lfd.sim.robot.PandaArms.ee_wrench`), is the one
  the eraser exerts beyond its own weight, as in the floating mode. The arm's links, hand and
  fingers collide with the board (:mod:`lfd.sim.robot`, *Contacts*); the hand and fingers do not
  collide with the eraser they hold, whose hold the constraint models.
* ``dt_s`` = 1 ms, 20 solver iterations.
* Ink: a ``ink_cell_m`` = 5 mm grid over the board holding an ink density in
  [0, 1]. Marks are seeded strokes (lines, zig-zags, scribbles) of
  ``stroke_width_m`` = 1 cm.
* Wear (phenomenological Archard-like law): every
  ``wear_every`` = 5 steps the normal force ``Fn`` is summed over the
  eraser-board contact points; if ``Fn > wear_threshold_N`` (2 N) the ink in
  the eraser's footprint (oriented rectangle from its pose) decays as
  ``ink *= exp(-k_wear (Fn - F0) / A * slip)``, with ``A`` the footprint area
  (m^2), ``slip`` the eraser's tangential displacement since the last update
  (m) and ``k_wear`` = 0.03 1/(Pa m): one pass of the 5 cm footprint at 6 N
  leaves about 37 % of the ink. The constants are phenomenological and not
  calibrated against the paper's hardware.

Metrics
-------
``erased_fraction`` = 1 - (remaining ink) / (initial ink); ``ink_area_m2``
(cells above half density times the cell area); ``mean_normal_force_N``
while in contact.

Point cloud
-----------
The paper registered the erasing task "directly on the red marks on the
board". Ink is a texture, not geometry, so a depth camera cannot separate it;
the colour filter is modelled directly: the cloud is the centres of the cells
whose ink density exceeds 0.5, on the board plane.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from lfd.control.plan import ControllerPlan
from lfd.sim.errors import SimulationDiverged
from lfd.sim.params import (
    BOARD_DEFAULTS,
    BOARD_RANGES,
    BOARD_TEACHER_DEFAULTS,
    BOARD_TEACHER_RANGES,
    check_params,
    check_ranges,
    critical_damping,
)
from lfd.sim.pybullet_util import connect, min_jerk, smooth_noise
from lfd.sim.robot import GRAVITY, FloatingGrippers, PandaArms, PandaTaskSpace, _Grasp
from lfd.sim.world import World, demo_schema

__all__ = [
    "BOARD_DEFAULTS",
    "BOARD_TEACHER_DEFAULTS",
    "WhiteboardWorld",
    "EraserArm",
    "whiteboard_teacher_plan",
    "erased_fraction",
    "make_ink",
    "BOARD_SCHEMA",
    "BOARD_RANGES",
    "BOARD_TEACHER_RANGES",
]

BOARD_SCHEMA = demo_schema("whiteboard", "(ink marks)")


def make_ink(
    rng: np.random.Generator, region_m, cell_m: float, width_m: float, n_strokes: int
) -> tuple[np.ndarray, np.ndarray]:
    """Seeded ink grid: ``(ink (ny, nx) in [0,1], cell centres (ny, nx, 2) m)`` over ``region_m``."""
    wx, wy = region_m
    nx, ny = int(round(wx / cell_m)), int(round(wy / cell_m))
    xs = (np.arange(nx) + 0.5) * cell_m - wx / 2
    ys = (np.arange(ny) + 0.5) * cell_m - wy / 2
    X, Y = np.meshgrid(xs, ys)
    C = np.stack([X, Y], -1)
    ink = np.zeros((ny, nx))
    pts_all = []
    for s in range(n_strokes):
        kind = s % 3
        if kind == 0:  # straight line
            a = rng.uniform([-0.4 * wx, -0.4 * wy], [0.4 * wx, 0.4 * wy])
            b = rng.uniform([-0.4 * wx, -0.4 * wy], [0.4 * wx, 0.4 * wy])
            pts = np.linspace(a, b, 50)
        elif kind == 1:  # zig-zag
            y0 = rng.uniform(-0.35 * wy, 0.35 * wy)
            xz = np.linspace(-0.4 * wx, 0.4 * wx, 7) + rng.normal(0, 0.01, 7)
            yz = y0 + np.where(np.arange(7) % 2 == 0, 1, -1) * rng.uniform(0.02, 0.05)
            pts = np.c_[xz, np.clip(yz, -0.45 * wy, 0.45 * wy)]
        else:  # scribble
            t = np.linspace(0, 1, 200)
            ctr = rng.uniform([-0.3 * wx, -0.3 * wy], [0.3 * wx, 0.3 * wy])
            pts = ctr + smooth_noise(rng, t * 4, 2, 0.05, max_freq_hz=1.0)
            pts = np.clip(pts, [-0.45 * wx, -0.45 * wy], [0.45 * wx, 0.45 * wy])
        pts_all.append(pts)
    from lfd.sim.pybullet_util import segment_polyline_distance

    flat = np.c_[C.reshape(-1, 2), np.zeros(nx * ny)]
    for pts in pts_all:
        d = segment_polyline_distance(flat, np.c_[pts, np.zeros(len(pts))]).reshape(ny, nx)
        ink = np.maximum(ink, (d <= width_m / 2).astype(float))
    return ink, C


def erased_fraction(ink0: np.ndarray, ink: np.ndarray) -> float:
    """1 - remaining / initial ink (1.0 for a board wiped clean, 0.0 if untouched).

    Raises ``ValueError`` if the initial board holds no ink.
    """
    tot = float(np.sum(ink0))
    if tot <= 0:
        raise ValueError("the initial board holds no ink; erased fraction is undefined (use n_strokes >= 1)")
    return float(1.0 - np.sum(ink) / tot)


class EraserArm(PandaTaskSpace):
    """One Panda holding a rigid payload of ``payload_kg`` at its fingertips.

    The payload's weight is part of the arm's model (``arms.support_force_N``):
    :meth:`PandaTaskSpace.step` and joint-space execution add ``payload_kg * g``
    upward to the commanded Cartesian force, and :meth:`PandaTaskSpace.ee_wrench`
    reports the force on the environment without it (the floating gripper's
    convention: commanded force minus gravity support).
    """

    def __init__(self, cid, base, base_yaw, start_pos, dt_s, payload_kg):
        super().__init__(cid, [base], [base_yaw], [start_pos], dt_s)
        # the arm's model (PandaTaskSpace.step / ee_wrench, joint-space execution) adds and removes it
        self.arms.support_force_N = np.array([[0.0, 0.0, float(payload_kg) * GRAVITY]])


class WhiteboardWorld(World):
    """A board with seeded ink marks and an eraser held by one floating gripper or one Panda."""

    kind = "whiteboard"
    check_every = 20

    def __init__(self, params: dict | None = None, seed: int = 0):
        self.params = prm = check_params(params, BOARD_DEFAULTS, "whiteboard world")
        check_ranges(prm, BOARD_RANGES)
        if prm["mode"] not in ("floating", "panda"):
            raise ValueError(f"whiteboard mode must be 'floating' or 'panda', got {prm['mode']!r}")
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.dt = float(prm["dt_s"])
        self.cid = cid = connect(self.dt, prm["solver_iterations"])
        bx, by = prm["board_size_m"]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[bx / 2, by / 2, 0.01], physicsClientId=cid)
        vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[bx / 2, by / 2, 0.01], rgbaColor=[1, 1, 1, 1], physicsClientId=cid
        )
        self.board = p.createMultiBody(0, col, vis, [0, 0, -0.01], physicsClientId=cid)
        p.changeDynamics(self.board, -1, lateralFriction=prm["friction"], physicsClientId=cid)
        self.ink, self.cells = make_ink(
            self.rng, prm["ink_region_m"], prm["ink_cell_m"], prm["stroke_width_m"], prm["n_strokes"]
        )
        off = self.rng.uniform(-0.03, 0.03, 2)
        self.cells = self.cells + off
        self.ink0 = self.ink.copy()
        ex, ey, ez = prm["eraser_size_m"]
        self.eraser_half = np.array([ex / 2, ey / 2, ez / 2])
        self.area = ex * ey
        start = np.array([[-bx / 2 + 0.08, -by / 2 + 0.1, 0.08]])
        if prm["mode"] == "panda":
            self.robot = EraserArm(
                cid, [0.0, -by / 2 - 0.35, 0.0], math.pi / 2, start[0], self.dt, payload_kg=prm["eraser_mass_kg"]
            )
            pos, quat = self.robot.ee_pose()
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=self.eraser_half.tolist(), physicsClientId=cid)
            vis = p.createVisualShape(
                p.GEOM_BOX, halfExtents=self.eraser_half.tolist(), rgbaColor=[0.1, 0.1, 0.1, 1], physicsClientId=cid
            )
            self.eraser = p.createMultiBody(
                prm["eraser_mass_kg"], col, vis, pos[0].tolist(), quat[0].tolist(), physicsClientId=cid
            )
            p.changeDynamics(self.eraser, -1, lateralFriction=prm["friction"], physicsClientId=cid)
            hold = p.createConstraint(
                self.robot.ids[0],
                PandaArms.EE_LINK,
                self.eraser,
                -1,
                p.JOINT_FIXED,
                [0, 0, 0],
                [0, 0, 0],
                [0, 0, 0],
                physicsClientId=cid,
            )
            p.changeConstraint(hold, maxForce=prm["grip_force_limit_N"], physicsClientId=cid)
            # the eraser sits in the fingers (their pads inside its box): that contact is the hold
            self.robot.arms.set_hand_contacts(0, self.eraser, -1, False)
            self.robot.arms.grip_limit = float(prm["grip_force_limit_N"])
            self.robot.arms.grasps[0] = _Grasp(hold, self.eraser, -1)
        else:
            self.robot = FloatingGrippers(
                cid,
                start,
                self.dt,
                mass_kg=prm["eraser_mass_kg"] + prm["gripper_mass_kg"],
                half_extents_m=self.eraser_half,
                collide=True,
                friction=prm["friction"],
                rgba=(0.1, 0.1, 0.1, 1),
                max_force_N=prm["max_force_N"],
                grip_force_limit_N=prm["grip_force_limit_N"],
            )
            self.eraser = self.robot.ids[0]
            self.robot.hold_anchors(0)  # held in the palm for the whole episode: force-checked
        self._last_xy = start[0, :2].copy()
        self._fn_sum = 0.0
        self._fn_n = 0
        self.last_fn = 0.0

    def normal_force(self) -> float:
        """Sum of the normal forces (N) of the eraser-board contacts."""
        cps = p.getContactPoints(self.eraser, self.board, physicsClientId=self.cid)
        return float(sum(c[9] for c in cps))

    def post_step(self, step: int) -> None:
        prm = self.params
        if step % prm["wear_every"] != 0:
            return
        x, q = p.getBasePositionAndOrientation(self.eraser, physicsClientId=self.cid)
        xy = np.asarray(x[:2])
        slip = float(np.linalg.norm(xy - self._last_xy))
        self._last_xy = xy
        fn = self.normal_force()
        self.last_fn = fn
        if fn > 0:
            self._fn_sum += fn
            self._fn_n += 1
        if step < 0 or fn <= prm["wear_threshold_N"] or slip <= 0:
            return
        R = np.asarray(p.getMatrixFromQuaternion(q)).reshape(3, 3)
        d = self.cells - xy
        lx = d[..., 0] * R[0, 0] + d[..., 1] * R[1, 0]
        ly = d[..., 0] * R[0, 1] + d[..., 1] * R[1, 1]
        inside = (np.abs(lx) <= self.eraser_half[0]) & (np.abs(ly) <= self.eraser_half[1])
        if inside.any():
            decay = math.exp(-prm["k_wear"] * (fn - prm["wear_threshold_N"]) / self.area * slip)
            self.ink[inside] *= decay

    def grasp_target(self, arm, pos):
        return None  # the eraser is held rigidly for the whole episode

    def check(self) -> None:
        self.robot.check()
        x, q = p.getBasePositionAndOrientation(self.eraser, physicsClientId=self.cid)
        if x[2] < -0.02:
            raise SimulationDiverged(
                f"eraser went through the board (z={x[2]:.3f} m) with dt={self.dt} s, eraser mass="
                f"{self.params['eraser_mass_kg']} kg, max Kp={self.robot._Kp_max:.4g} N/m: lower the pressing force "
                "or the vertical gain, or lower dt_s"
            )

    def metrics(self) -> dict[str, float]:
        return {
            "erased_fraction": erased_fraction(self.ink0, self.ink),
            "ink_area_m2": float((self.ink > 0.5).sum() * self.params["ink_cell_m"] ** 2),
            "mean_normal_force_N": self._fn_sum / self._fn_n if self._fn_n else 0.0,
            **self.outcomes(),
        }

    def cloud(self) -> np.ndarray:
        """Ink-mark points (cells with ink > 0.5) on the board plane, (P, 3) m."""
        m = self.ink > 0.5
        xy = self.cells[m]
        return np.c_[xy, np.zeros(len(xy))]

    def ink_bbox(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.ink > 0.05
        xy = self.cells[m]
        return xy.min(0), xy.max(0)


def whiteboard_teacher_plan(
    world: WhiteboardWorld, seed: int, params: dict | None = None, sample_dt: float = 0.01
) -> ControllerPlan:
    """Scripted eraser demonstrator: one wiping pattern for every board, as a person wipes.

    The pattern is the same on every board and in every demo: boustrophedon
    passes along x over the area the marks are written in (``ink_region_m``
    plus ``margin_m``), i.e. a fixed number of passes at a fixed spacing,
    centred where the writing is (the centre of the ink's bounding box, what
    a person sees) and placed by hand to within ``offset_m`` (std). Demos
    differ only as a person's do: speed (``speed_jitter``), pressing force
    (``force_jitter``), hand wobble (``noise_m``) and that placement. (A
    pattern planned from each board's own ink made the demos disagree in the
    number and place of their passes, and the learned in-plane gains
    collapsed.)

    Stage 0 (position-driven): reach above the first pass and descend to the
    board. Stage 1 (force-driven in z): the passes, with the robot's default stiffness in the plane
    (``default_Kp_N_m``), soft in z
    (``z_Kp_N_m``, target at the board surface) with a downward feed-forward
    force ``press_force_N``; then lift.
    """
    tp = check_params(params, BOARD_TEACHER_DEFAULTS, "whiteboard teacher")
    check_ranges(tp, BOARD_TEACHER_RANGES)
    rng = np.random.default_rng(20_000 + int(seed))
    kxy = float(world.params["default_Kp_N_m"])
    speed = tp["pass_speed_m_s"] * (1.0 + rng.uniform(-tp["speed_jitter"], tp["speed_jitter"]))
    fpress = tp["press_force_N"] * (1.0 + rng.uniform(-tp["force_jitter"], tp["force_jitter"]))
    # one wiping pattern for every board: the written area (ink_region_m, where the marks are drawn)
    # plus a margin, centred where the writing is, placed by hand to within offset_m
    lo_i, hi_i = world.ink_bbox()
    centre = (lo_i + hi_i) / 2 + rng.normal(0.0, tp["offset_m"], 2)
    half = np.asarray(world.params["ink_region_m"], float) / 2 + tp["margin_m"]
    lo, hi = centre - half, centre + half
    hx, hy, hz = world.eraser_half
    step_y = 2 * hy * (1.0 - tp["pass_overlap"])
    n_pass = max(1, int(math.ceil((hi[1] - lo[1] - 2 * hy) / step_y)) + 1)
    ys = lo[1] + hy + np.arange(n_pass) * step_y
    ys = np.minimum(ys, max(hi[1] - hy, lo[1] + hy))
    x_a, x_b = lo[0] + hx, hi[0] - hx
    z_touch = hz  # eraser centre height when resting on the board
    start, _ = world.robot.ee_pose()
    # waypoints
    wps = [start[0], np.array([x_a, ys[0], z_touch + 0.02]), np.array([x_a, ys[0], z_touch])]
    durs = [tp["reach_s"] * 0.7, tp["reach_s"] * 0.3]
    for i, y in enumerate(ys):
        xs = (x_a, x_b) if i % 2 == 0 else (x_b, x_a)
        if i > 0:
            wps.append(np.array([xs[0], y, z_touch]))
            durs.append(max(abs(ys[i] - ys[i - 1]) / speed, 0.2))
        wps.append(np.array([xs[1], y, z_touch]))
        durs.append(max(abs(x_b - x_a) / speed, 0.2))
    wps.append(wps[-1] + np.array([0, 0, 0.05]))
    durs.append(tp["lift_s"])
    tk = np.r_[0.0, np.cumsum(durs)]
    t = np.arange(0.0, tk[-1] + 1e-9, sample_dt)
    pos = np.empty((t.size, 3))
    for i in range(len(durs)):
        sel = (t >= tk[i]) & (t <= tk[i + 1])
        pos[sel] = min_jerk(t[sel], tk[i], tk[i + 1], wps[i], wps[i + 1])
    t_erase0 = tk[2]
    t_erase1 = tk[-2]
    erasing = (t >= t_erase0) & (t < t_erase1)
    pos[:, :2] += smooth_noise(rng, t, 2, tp["noise_m"]) * erasing[:, None]
    vel = np.gradient(pos, t, axis=0)
    m = world.robot.mass
    ramp = np.clip((t - t_erase0) / 0.3, 0, 1) * np.clip((t_erase1 - t) / 0.2, 0, 1)
    kz = kxy + (tp["z_Kp_N_m"] - kxy) * ramp
    Kp = np.zeros((t.size, 1, 3, 3))
    Kp[:, 0, 0, 0] = Kp[:, 0, 1, 1] = kxy
    Kp[:, 0, 2, 2] = kz
    # the robot's default damping at its default stiffness, critical (for the hand's mass) elsewhere
    Kv = 2.0 * np.sqrt(Kp * m) * (world.params["default_Kv_N_s_m"] / critical_damping(kxy, m))
    force = np.zeros((t.size, 1, 3))
    force[:, 0, 2] = -fpress * ramp
    grip = np.ones((t.size, 1), int)
    stage = (t >= t_erase0).astype(int)
    return ControllerPlan(
        t,
        pos[:, None],
        vel[:, None],
        force,
        Kp,
        Kv,
        grip,
        stage,
        meta={
            "teacher": "whiteboard_erase",
            "speed_m_s": speed,
            "press_force_N": fpress,
            "n_passes": int(n_pass),
            "pass_y_m": [float(y) for y in ys],
            "pass_x_m": [float(x_a), float(x_b)],
        },
    )
