"""Parameters of the PyBullet worlds: defaults, physical ranges and stages, as plain data.

Every world and teacher parameter of the deformable-object tasks (flat, SI units; see the task
modules :mod:`lfd.sim.rope`, :mod:`lfd.sim.towel`, :mod:`lfd.sim.whiteboard`, :mod:`lfd.sim.pipe`
and :mod:`lfd.sim.robot` for what they mean), the ranges of the physics each world models and the
checks of both. Each task's spec (:mod:`lfd.tasks`) gathers its tables; :mod:`lfd.config` builds
the ``task`` schemas from the specs without importing a simulator (this module imports only
:mod:`math`).
"""

from __future__ import annotations

import math

__all__ = [
    "COMMON",
    "check_params",
    "check_ranges",
    "critical_damping",
    "PANDA_CARTESIAN_MASS_KG",
    "PANDA_MAX_FORCE_N",
    "GRIP_SLIP_FORCE_N",
    "DEFAULT_KP_N_M",
    "DEFAULT_KV_N_S_M",
    "ROBOT_DEFAULTS",
    "ROBOT_RANGES",
    "ROPE_DEFAULTS",
    "ROPE_RANGES",
    "ROPE_TEACHER_DEFAULTS",
    "ROPE_TEACHER_RANGES",
    "BOARD_DEFAULTS",
    "BOARD_RANGES",
    "BOARD_TEACHER_DEFAULTS",
    "BOARD_TEACHER_RANGES",
    "TOWEL_DEFAULTS",
    "TOWEL_RANGES",
    "TOWEL_TEACHER_DEFAULTS",
    "TOWEL_TEACHER_RANGES",
    "PIPE_DEFAULTS",
    "PIPE_RANGES",
    "PIPE_TEACHER_DEFAULTS",
    "PIPE_HAND_SPAN_Y_M",
    "PIPE_HAND_CLEARANCE_M",
    "PIPE_MIN_BASE_SEPARATION_M",
]


# --------------------------------------------------------------- robot
#: Translational Cartesian inertia of the Panda at the studies' start poses (kg); see :mod:`lfd.sim.robot`.
PANDA_CARTESIAN_MASS_KG = 6.5

#: Force the Panda can exert in every direction at those poses (N), from its joint torque limits.
PANDA_MAX_FORCE_N = 50.0

#: Franka Hand: 70 N continuous grasp force x friction 0.3 x two pads (N).
GRIP_SLIP_FORCE_N = 2 * 0.3 * 70.0

#: The robot's default (position-driven) Cartesian stiffness (N/m): the teachers' reaching spring, the
#: baselines' fixed gain and the prior of ours (paper 001 Sec. VI-B: K0 "on the same order as the default
#: PD gains"). 1500 N/m holds a 6.5 kg hand to 4 mm against the heaviest feed-forward force of the demos.
DEFAULT_KP_N_M = 1500.0


def critical_damping(Kp: float, mass_kg: float, ratio: float = 1.0) -> float:
    """Damping ``2 ζ sqrt(Kp m)`` (N s/m) of a mass-spring with ratio ``ζ``."""
    return 2.0 * float(ratio) * math.sqrt(float(Kp) * float(mass_kg))


#: The robot's default damping (N s/m): critical for the default stiffness and the arm's mass.
DEFAULT_KV_N_S_M = round(critical_damping(DEFAULT_KP_N_M, PANDA_CARTESIAN_MASS_KG), 1)

#: Physical range of the robot's parameters (task.params keys): key -> (low, high), SI units.
ROBOT_RANGES: dict = {
    "gripper_mass_kg": (0.05, 50.0),
    "max_force_N": (1.0, 500.0),
    "grip_force_limit_N": (1.0, 500.0),
    "default_Kp_N_m": (1.0, 1e4),
    "default_Kv_N_s_m": (0.0, 2e3),
}

#: Robot parameters shared by every PyBullet world (task.params keys); SI units.
ROBOT_DEFAULTS: dict = {
    "gripper_mass_kg": PANDA_CARTESIAN_MASS_KG,
    "max_force_N": PANDA_MAX_FORCE_N,
    "grip_force_limit_N": GRIP_SLIP_FORCE_N,
    "default_Kp_N_m": DEFAULT_KP_N_M,
    "default_Kv_N_s_m": DEFAULT_KV_N_S_M,
}


# -------------------------------------------------------------- checks
def check_params(params: dict | None, defaults: dict, what: str) -> dict:
    """Merge ``params`` over ``defaults``; unknown keys raise ``ValueError`` naming them."""
    params = dict(params or {})
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise ValueError(f"unknown {what} parameter(s) {unknown}; known: {sorted(defaults)}")
    out = dict(defaults)
    out.update(params)
    return out


def check_ranges(params: dict, ranges: dict, prefix: str = "task.params") -> None:
    """Refuse a parameter outside the physical range its world models, in one line.

    Parameters
    ----------
    params : dict
        Parameter values (SI units).
    ranges : dict
        ``key -> (low, high)``; a list value is checked element-wise.
    prefix : str
        Config path the keys are reported under.

    Raises
    ------
    ValueError
        Naming the key, the value, the range and, where the value looks like
        centimetres or millimetres of a length in metres, the value in metres.
    """
    for key, (lo, hi) in ranges.items():
        if key not in params:
            continue
        v = params[key]
        vals = list(v) if isinstance(v, (list, tuple)) else [v]
        for i, x in enumerate(vals):
            name = f"{prefix}.{key}" + (f"[{i}]" if isinstance(v, (list, tuple)) else "")
            try:
                xf = float(x)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a number, got {x!r}") from None
            if math.isfinite(xf) and lo <= xf <= hi:
                continue
            hint = ""
            if key.endswith("_m") and math.isfinite(xf):
                for scale, unit in ((100.0, "centimetres"), (1000.0, "millimetres")):
                    if lo <= xf / scale <= hi:
                        hint = f" ({x:g} looks like {unit}: use {xf / scale:g} m)"
                        break
            raise ValueError(f"{name}={x!r} is outside the range this world models, [{lo:g}, {hi:g}]{hint}")


# ---------------------------------------------------------------- rope
#: World parameters (SI units). Mirrored by the Hydra group ``conf/world/rope``.
ROPE_DEFAULTS: dict = {
    "length_m": 1.30,  # rope length (paper: 130 / 160 / 200 cm)
    "segment_m": 0.02,  # capsule length, 2 cm
    "radius_m": 0.005,  # capsule radius, 5 mm (Lee et al. ROPE_RADIUS)
    "line_density_kg_m": 0.2,  # 4 g per 2 cm segment
    "friction": 0.5,
    "lin_damping": 0.4,
    "ang_damping": 0.4,
    "joint_max_force_N": 1e4,
    "dt_s": 1e-3,
    "substeps": 4,  # solver sub-steps per dt (the chain's stretch under tension, see lfd.sim.rope)
    "solver_iterations": 20,  # per sub-step
    **ROBOT_DEFAULTS,
    "max_stretch_ratio": 1.2,
    "knot_scale_m": 0.03,  # trefoil unit; loop ~ 4.4 x this
    "knot_height_m": 0.012,  # crossing height amplitude
    "layout_length_m": 1.3,  # the ends lie as on a rope of this length; extra length goes into the knot's loop
    "settle_s": 0.5,
    "mode": "floating",  # "floating" | "panda"
    "camera_height_m": 1.0,
    "image_width": 320,
    "image_height": 240,
}

#: Physical range the rope world models: key -> (low, high), SI units.
ROPE_RANGES: dict = {
    "length_m": (1.0, 3.0),
    "segment_m": (0.01, 0.05),
    "radius_m": (0.002, 0.02),
    "line_density_kg_m": (0.01, 1.0),
    "dt_s": (1e-4, 2e-3),
    "substeps": (1, 16),
    "solver_iterations": (1, 500),
    **ROBOT_RANGES,
    "knot_scale_m": (0.01, 0.1),
    "layout_length_m": (1.0, 3.0),
    "camera_height_m": (0.3, 3.0),
}

#: Fingertip-centre workspace of one Franka Panda with the fingers pointing down, at 0.006-0.12 m
#: above its base plane: the annulus ``(inner, outer)`` radius (m) about the base's vertical axis that
#: the per-step IK of :func:`lfd.sim.joint_execution.joint_trajectory` reaches within 5 mm. Measured on
#: the URDF (``pybullet_data/franka_panda``) along radial lines 0-75 degrees either side of the base's
#: forward axis: outer 0.800-0.815 m at every height and direction (the Franka datasheet's maximum
#: reach, 855 mm, is the arm's; the hand pointing down costs the difference); inner 0.225-0.265 m
#: ahead of the base, up to 0.40 m at 75 degrees and 0.12 m. The rope placement keeps its hands'
#: paths between 0.27 m and 0.80 m.
PANDA_DOWN_REACH_M = (0.27, 0.80)

#: Rope a tight overhand knot takes up, in rope diameters: rope length minus the end-to-end
#: distance when the knot has jammed. Measured on the capsule rope (1 cm, :mod:`lfd.sim.rope`) by
#: pulling both ends of the seeded scenes apart at 5 cm/s with the floating grippers (300 N/m)
#: until the tension reached 5 N (``benchmarks/rope_reach.py``): 0.134-0.174 m on 1.2-2.5 m ropes
#: (seed 0 at eight lengths 0.134-0.143 m; seeds 1-4 0.154-0.174 m at 1.3 m, 0.153 m at 2.0 m,
#: 0.153-0.155 m at 2.5 m). The loop had then closed to 0.9-2.0 cm, and at 10 N the span was only
#: 3-6 mm larger. The steps of 2 cm are the chain's segments: the knot jams on 7-9 of them. This is
#: the smallest take-up measured, so the largest span a tight knot needs (a knot's size scales
#: with the rope's diameter).
ROPE_TIGHT_KNOT_TAKEUP_DIAMETERS = 13.4

#: Range of the teacher's parameters (SI units).
ROPE_TEACHER_RANGES: dict = {
    "reach_s": (0.1, 30.0),
    "tighten_s": (0.1, 30.0),
    "pull_Kp_N_m": (0.0, 1e4),
    "pull_axis_Kp_N_m": (0.0, 1e4),
    "grasp_clearance_m": (0.0, 0.05),
    "pull_force_N": (0.0, 50.0),
    "pull_distance_m": (0.0, 1.0),
}

#: Teacher parameters (SI units). The demonstrator reaches both ends with the
#: robot's default gains (``default_Kp_N_m``, ``default_Kv_N_s_m``), closes the
#: grippers, then pulls the ends apart with a soft spring and an outward
#: feed-forward force (force-driven).
ROPE_TEACHER_DEFAULTS: dict = {
    "reach_s": 1.0,
    "tighten_s": 2.5,
    "hold_s": 0.3,
    "pull_Kp_N_m": 40.0,  # across the pull
    "pull_axis_Kp_N_m": 0.0,  # along the pull: none, the hands go until the knot jams
    "pull_force_N": 5.0,
    "pull_distance_m": 0.25,
    "lift_m": 0.03,
    "grasp_clearance_m": 0.012,  # fingertip-centre height at the grasp: the pads (8 mm below it) 4 mm above the table
    "speed_jitter": 0.15,  # relative
    "force_jitter": 0.15,  # relative
    "stop_jitter": 0.15,  # relative: where a person's pull target lies (the same spread as speed and force)
    "noise_m": 0.004,  # hand wobble std
}


# ---------------------------------------------------------- whiteboard
#: World parameters (SI units).
BOARD_DEFAULTS: dict = {
    "board_size_m": (0.7, 0.5),
    "ink_region_m": (0.36, 0.24),  # marks are drawn inside this centred region
    "ink_cell_m": 0.005,
    "stroke_width_m": 0.01,
    "n_strokes": 4,
    "eraser_size_m": (0.05, 0.12, 0.03),  # x (motion), y (long axis), z
    "eraser_mass_kg": 0.1,
    "friction": 0.4,
    "k_wear": 0.03,  # 1/(Pa m)
    "wear_threshold_N": 2.0,
    "wear_every": 5,
    "dt_s": 1e-3,
    "solver_iterations": 20,
    **ROBOT_DEFAULTS,
    "mode": "floating",  # "floating" | "panda"
}

#: Physical range the whiteboard world models: key -> (low, high), SI units.
BOARD_RANGES: dict = {
    "board_size_m": (0.2, 2.0),
    "ink_region_m": (0.05, 1.9),
    "ink_cell_m": (0.001, 0.02),
    "stroke_width_m": (0.002, 0.05),
    "eraser_size_m": (0.01, 0.3),
    "eraser_mass_kg": (0.01, 2.0),
    "dt_s": (1e-4, 2e-3),
    **ROBOT_RANGES,
}

#: Teacher parameters: position-driven approach, then a boustrophedon over the
#: marks with stiff in-plane springs, a soft vertical spring and a pressing force.
BOARD_TEACHER_DEFAULTS: dict = {
    "reach_s": 1.0,
    "pass_speed_m_s": 0.15,
    "pass_overlap": 0.25,  # fraction of the eraser length shared by neighbouring passes
    "margin_m": 0.02,
    "z_Kp_N_m": 100.0,
    "press_force_N": 6.0,
    "lift_s": 0.4,
    "speed_jitter": 0.15,
    "force_jitter": 0.15,
    "noise_m": 0.003,
    "offset_m": 0.005,  # std of where the person places the wiping pattern (per demo, in x and y)
}

#: Range of the teacher's parameters (a person wiping a board).
BOARD_TEACHER_RANGES: dict = {
    "offset_m": (0.0, 0.05),
    "pass_speed_m_s": (0.01, 1.0),
    "press_force_N": (0.0, 40.0),
    "z_Kp_N_m": (0.0, 1e4),
}


# --------------------------------------------------------------- towel
#: World parameters (SI units).
TOWEL_DEFAULTS: dict = {
    "width_m": 0.68,
    "height_m": 0.42,
    "spacing_m": 0.04,
    "areal_density_kg_m2": 0.9,
    "stiffness_factor": 0.85,  # k = factor * m_node / dt^2
    "damping_stiffness": 0.1,
    "friction": 0.8,
    "self_collision": False,
    "dt_s": 1e-3,
    "solver_iterations": 20,
    **ROBOT_DEFAULTS,
    "crumple": True,
    "yaw_max_rad": 0.52,
    "n_bumps_min": 3,
    "n_bumps_max": 4,
    "bump_radius_m": 0.06,
    "bump_height_m": 0.10,
    "bump_region": 0.45,
    "drop_height_m": 0.03,
    "drape_s": 0.7,
    "settle_s": 0.6,
    "max_stretch_ratio": 2.0,
    "mode": "floating",  # "floating" | "panda"
    "panda_setback_m": 0.42,  # mode "panda": arm bases this far in front of the towel's centroid (-y)
    "panda_lateral_offset_m": 0.3,  # ... and this far outside the towel's half-width (x = c_x -+ (W/2 + offset))
    "image_width": 320,
    "image_height": 240,
}

#: Physical range the towel world models: key -> (low, high), SI units (the paper's towels are
#: 68 x 42 to 90 x 42 cm; the cloth mesh needs >= 3 nodes a side and <= 8k nodes).
TOWEL_RANGES: dict = {
    "width_m": (0.1, 1.5),
    "height_m": (0.1, 1.5),
    "spacing_m": (0.01, 0.1),
    "areal_density_kg_m2": (0.05, 3.0),
    "dt_s": (2e-4, 2.5e-3),
    **ROBOT_RANGES,
    "yaw_max_rad": (0.0, math.pi),
    "n_bumps_min": (1, 10),
    "n_bumps_max": (1, 10),
    "bump_radius_m": (0.01, 0.3),
    "bump_height_m": (0.01, 1.0),
    "bump_region": (0.0, 1.0),
    "drop_height_m": (0.0, 1.0),
    "panda_setback_m": (0.0, 1.5),
    "panda_lateral_offset_m": (0.0, 1.0),
}

#: Range of the teacher's parameters.
TOWEL_TEACHER_RANGES: dict = {
    "stretch_force_N": (0.0, 50.0),
    "spread_Kp_N_m": (0.0, 1e4),
    "hem_rest_m": (0.0, 0.5),
    "taut_sag_fraction": (0.005, 0.5),
    "stretch_s": (0.05, 30.0),
    "stop_jitter": (0.0, 0.5),
}

#: Teacher parameters (see :func:`lfd.sim.towel.towel_straighten_plan` for each one's source).
#: Straighten: grasp the two corners of the near long edge, lift them and pull the edge taut along
#: the towel's own edge (a soft spring towards a span beyond the full width plus an outward force
#: from the towel's weight), lay it out, release. Fold: ``stretch_force_N`` keeps the folded edge
#: straight.
TOWEL_TEACHER_DEFAULTS: dict = {
    "reach_s": 0.8,
    "lift_s": 1.2,
    "lay_s": 1.0,
    "release_s": 0.4,
    "stretch_s": 0.8,  # straighten: pull the lifted edge taut over this time
    "hang_s": 0.4,  # hold the lifted edge still so the towel hangs straight
    "hem_rest_m": 0.03,  # straighten: lift height = towel height H - this (its lower edge rests on the table)
    "lay_height_m": 0.03,
    "spread_Kp_N_m": 30.0,
    "stretch_force_N": 1.5,  # fold: outward force along the folded edge (both hands together)
    "taut_sag_fraction": 0.05,  # straighten: edge sag / span a person pulls to: pull = m g / (8 x this)
    "stop_jitter": 0.1,  # straighten: relative spread of where the person stops the lay
    "speed_jitter": 0.1,
    "force_jitter": 0.15,
    "noise_m": 0.005,
}


# ---------------------------------------------------------------- pipe
PIPE_DEFAULTS: dict = {
    **{k: v for k, v in ROPE_DEFAULTS.items() if k not in ("knot_scale_m", "knot_height_m")},
    "pipe_radius_m": 0.02,
    "pipe_height_m": 0.12,
    "pipe_length_m": 0.4,
    "wrap_radius_m": 0.10,
    "wrap_pitch_m": 0.03,
    "leg_angle_rad": 0.5236,  # 30 degrees: each leg's angle from +x on the table (lfd.sim.pipe, *Scene*)
}

#: Physical range the pipe world models (the rope's, plus the pipe).
PIPE_RANGES: dict = {
    **{k: v for k, v in ROPE_RANGES.items() if k != "knot_scale_m"},
    "pipe_radius_m": (0.005, 0.2),
    "wrap_radius_m": (0.02, 0.5),
    "leg_angle_rad": (0.0, 1.2),
}

#: Span (m) of one Franka Hand (``panda_hand`` and both fingers, half open) along its finger axis, which
#: points along the world's y with the fingers pointing down (:class:`lfd.sim.robot.PandaTaskSpace`'s
#: ``quat_des``, whatever the base's yaw): the bounding box PyBullet reports for ``pybullet_data``'s
#: ``panda.urdf`` collision meshes, measured (0.213 m along y, 0.071 m along x, 0.146 m tall).
PIPE_HAND_SPAN_Y_M = 0.213
#: Clearance (m) the pipe world leaves between two hands holding the legs' ends: the ends must lie at
#: least ``PIPE_HAND_SPAN_Y_M + PIPE_HAND_CLEARANCE_M`` apart in y (panda mode). 5 cm, 2.5 cm per hand,
#: more than a hand's lateral error at the grasp: the teacher's wobble (``noise_m`` 4 mm sd, 1.2 cm at
#: 3 sd) and the ends' motion while the dropped rope settles (at most 2 mm, measured on seeds 0-4 at
#: 1.3 and 1.6 m).
PIPE_HAND_CLEARANCE_M = 0.05
#: Least distance (m) between the two Pandas' bases the pipe world accepts: twice the 0.25 m that the
#: bounding boxes of the links standing at the base (``panda_link0``, ``panda_link1``, up to 0.54 m high)
#: reach from the base's axis (measured), so the two shoulders cannot touch whatever the arms do.
PIPE_MIN_BASE_SEPARATION_M = 0.5

PIPE_TEACHER_DEFAULTS: dict = {**ROPE_TEACHER_DEFAULTS, "pull_distance_m": 0.35, "lift_m": 0.1}


# ------------------------------------------------------------------- tasks
#: Parameters common to every task (SI units):
#:
#: * ``record_dt_s``: the sampling period of the recorded demos (s).
#: * ``settle_after_s``: how long every executed plan (teacher, replay of a learned plan, every
#:   method) holds its last setpoint before the outcome is measured
#:   (:func:`lfd.sim.world.execute_plan`, :func:`lfd.sim.joint_execution.execute_joint_plan`).
#:   0.5 s, from the settling times of what moves at a plan's end: a hand at the robot's default
#:   gains (``DEFAULT_KP_N_M`` on the arm's 6.5 kg, critically damped, ``ω = 15.2 rad/s``) is within
#:   2 % of its setpoint after ``5.8 / ω`` = 0.38 s; a rope segment sliding on the table at 0.1 m/s
#:   stops by friction (``μ g`` = 4.9 m/s², μ = 0.5) within 20 ms; a towel edge released at
#:   ``lay_height_m`` (3 cm) lands within ``sqrt(2 h / g)`` = 78 ms; and 0.5 s is the time the rope
#:   world gives a dropped rope to come to rest (``settle_s``). A plan whose gains are lower than the
#:   default settles more slowly: that is the method's, not the measurement's.
COMMON: dict = {"record_dt_s": 0.01, "settle_after_s": 0.5}
