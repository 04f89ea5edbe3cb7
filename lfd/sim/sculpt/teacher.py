r"""Human-like demonstrator and device sensors for the sculpting task.

The task (paper 000, Sec. IV-A): the user inserts the tool normally into the
plasticine to a depth, then engraves a fixed parallel length. Demonstrations
differ in depth and insertion speed (deeper is slower: "demonstrations require
longer time when we push harder into the object"), and share the parallel
length.

Demonstrator model
------------------
A person plans a smooth motion and tracks it with delayed feedback:

* **Plan.** Minimum-jerk insertion from the surface to the depth ``d`` in
  ``T_ins = d / v_ins`` (``v_ins`` is the mean insertion speed), a dwell,
  then a minimum-jerk parallel stroke of length ``L`` in ``T_par = L / v_par``
  while holding the depth, and a final dwell.
* **Own speed.** Each demonstration's durations are scaled by
  ``1 + speed_jitter * N(0, 1)`` and its depth by ``1 + depth_jitter * N(0, 1)``:
  a person never repeats a motion exactly.
* **Control.** ``f(t) = f_ff(t) + K_h e(t) + B_h ed(t) + K_i int e + n(t)`` with
  ``e(t) = x_des(t) - x(t - tau)``: feed-forward from an internal model of the
  device (``M xdd_des + D xd_des + K x_des``; the person knows how the device
  feels in air, not the clay), arm-impedance feedback on the state perceived
  with the reaction delay ``tau`` (~120 ms for haptic/visual corrections), a
  slow integral correction (the person keeps pushing until the tool is where
  they want it: the clay's yield force would otherwise leave a steady lag),
  and motor noise.
* **Motor noise.** Signal-dependent (``sigma = sigma_0 + k |f|``, Harris &
  Wolpert) and band-limited (first-order low-pass at ``motor_noise_cutoff_Hz``,
  the physiological-tremor band).

Sensors (what the real device records)
--------------------------------------
* Encoders: positions quantised to ``encoder_resolution_m`` (1 um linear
  encoders).
* Velocity and acceleration *estimated* from the quantised positions: central
  differences followed by a zero-phase 2nd-order Butterworth low-pass at
  ``filter_cutoff_Hz`` (offline post-processing, as for recorded demos).
* Force sensor: the applied force plus white noise ``force_noise_N`` quantised
  to ``force_resolution_N``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...align.derivatives import estimate_derivatives
from ...data import Demo
from .device import SculptWorld, Trajectory
from .params import DemonstratorParams, SensorParams

__all__ = [
    "SculptTaskParams",
    "min_jerk",
    "plan_engraving",
    "demonstrate",
    "sense",
    "synthesize_demos",
]


@dataclass(frozen=True)
class SculptTaskParams:
    """The demonstrated task: one entry per demonstration (paper: 3 demos).

    Attributes
    ----------
    depths_m : tuple of float
        Target insertion depth of each demo (m).
    insertion_speeds_m_s : tuple of float
        Mean insertion speed of each demo (m/s); deeper is slower.
    parallel_speeds_m_s : tuple of float
        Mean engraving speed of each demo (m/s); deeper is slower.
    parallel_length_m : float
        Engraved length, the same in every demo (m).
    """

    depths_m: tuple = (0.008, 0.012, 0.016)
    insertion_speeds_m_s: tuple = (0.005, 0.004, 0.003)
    parallel_speeds_m_s: tuple = (0.012, 0.010, 0.008)
    parallel_length_m: float = 0.03

    def __post_init__(self):
        n = len(self.depths_m)
        if n < 1:
            raise ValueError("task.depths_m must list at least one depth")
        for k in ("insertion_speeds_m_s", "parallel_speeds_m_s"):
            if len(getattr(self, k)) != n:
                raise ValueError(
                    f"task.{k} has {len(getattr(self, k))} entries but task.depths_m has {n}; give one per "
                    "demonstration"
                )
        for k in ("depths_m", "insertion_speeds_m_s", "parallel_speeds_m_s"):
            for i, v in enumerate(getattr(self, k)):
                if not (math.isfinite(v) and v > 0):
                    raise ValueError(f"task.{k}[{i}] must be a finite number > 0, got {v!r}")
        if not (math.isfinite(self.parallel_length_m) and self.parallel_length_m > 0):
            raise ValueError(f"task.parallel_length_m must be > 0, got {self.parallel_length_m!r}")

    @property
    def n_demos(self) -> int:
        return len(self.depths_m)


def min_jerk(t: np.ndarray, t0: float, T: float, x0: float, x1: float):
    """Minimum-jerk segment from ``x0`` at ``t0`` to ``x1`` at ``t0 + T``.

    Returns position, velocity and acceleration arrays of the shape of ``t``
    (held constant outside the segment).
    """
    tau = np.clip((t - t0) / T, 0.0, 1.0)
    inside = (t >= t0) & (t <= t0 + T)
    dx = x1 - x0
    x = x0 + dx * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    xd = np.where(inside, dx / T * (30 * tau**2 - 60 * tau**3 + 30 * tau**4), 0.0)
    xdd = np.where(inside, dx / T**2 * (60 * tau - 180 * tau**2 + 120 * tau**3), 0.0)
    return x, xd, xdd


def plan_engraving(depth: float, v_ins: float, length: float, v_par: float, dwell: float, dt: float):
    """Desired trajectory of one demonstration.

    Returns
    -------
    t : ndarray, shape (N,)
    x, xd, xdd : ndarray, shape (N, 2)
        Desired ``[normal, parallel]`` position, velocity, acceleration.
    phase : ndarray of int, shape (N,)
        0 during insertion (and the first dwell), 1 during engraving.
    """
    T_ins = depth / v_ins
    T_par = length / v_par
    t_par0 = T_ins + dwell
    T_total = t_par0 + T_par + dwell
    n = int(round(T_total / dt)) + 1
    t = np.arange(n) * dt
    xn, xdn, xddn = min_jerk(t, 0.0, T_ins, 0.0, depth)
    xp, xdp, xddp = min_jerk(t, t_par0, T_par, 0.0, length)
    phase = (t >= t_par0).astype(np.int64)
    return t, np.c_[xn, xp], np.c_[xdn, xdp], np.c_[xddn, xddp], phase


def demonstrate(
    world: SculptWorld, plan, demonstrator: DemonstratorParams, rng: np.random.Generator, label: str = "demonstration"
) -> Trajectory:
    """Let the human-like demonstrator track ``plan`` on the device.

    Parameters
    ----------
    world : SculptWorld
    plan : tuple
        Output of :func:`plan_engraving`.
    demonstrator : DemonstratorParams
    rng : numpy.random.Generator
        Source of motor noise.
    """
    t, x_des, xd_des, xdd_des, phase = plan
    dev = world.device
    n = t.shape[0]
    dt = dev.dt_s
    delay = int(round(demonstrator.reaction_delay_s / dt))
    f_ff = dev.mass_kg * xdd_des + dev.damping_Ns_m * xd_des + dev.stiffness_N_m * x_des
    a = math.exp(-2.0 * math.pi * demonstrator.motor_noise_cutoff_Hz * dt)
    b = math.sqrt(1.0 - a * a)
    white = rng.standard_normal((n, 2))
    noise = np.empty((n, 2))
    state = np.zeros(2)
    for k in range(n):
        state = a * state + b * white[k]
        noise[k] = state
    hist_x = np.zeros((n, 2))
    hist_v = np.zeros((n, 2))
    kp, kd, ki = demonstrator.kp_N_m, demonstrator.kd_Ns_m, demonstrator.ki_N_ms
    integ = [0.0, 0.0]
    leak = 0.5  # s, the correction fades (no wind-up), as a person re-plans
    s0, srel = demonstrator.motor_noise_N, demonstrator.motor_noise_rel
    xd_l, vd_l, ff_l, nz_l = x_des.tolist(), xd_des.tolist(), f_ff.tolist(), noise.tolist()

    def controller(k, _t, x, v):
        hist_x[k] = x
        hist_v[k] = v
        j = k - delay if k >= delay else 0
        px, pv = hist_x[j], hist_v[j]
        out = []
        for i in range(2):
            e = xd_l[k][i] - px[i]
            integ[i] += (e - integ[i] / leak) * dt
            f = ff_l[k][i] + kp * e + kd * (vd_l[k][i] - pv[i]) + ki * integ[i]
            out.append(f + (s0 + srel * abs(f)) * nz_l[k][i])
        return out[0], out[1]

    traj = world.simulate(controller, n, label=label)
    traj.info.update(x_des=x_des, xd_des=xd_des, xdd_des=xdd_des, phase=phase)
    return traj


def sense(traj: Trajectory, sensors: SensorParams, rng: np.random.Generator, dt: float) -> dict:
    """Turn a true trajectory into what the device records (see module docstring).

    Returns a dict of ``sculpt``-schema channels.
    """
    res = sensors.encoder_resolution_m
    x_meas = np.round(traj.x / res) * res if res > 0 else traj.x.copy()
    xd, xdd = estimate_derivatives(x_meas, dt, sensors.filter_cutoff_Hz)
    f = traj.f_applied + sensors.force_noise_N * rng.standard_normal(traj.f_applied.shape)
    if sensors.force_resolution_N > 0:
        f = np.round(f / sensors.force_resolution_N) * sensors.force_resolution_N
    ch = {
        "t_s": traj.t.copy(),
        "x_m": x_meas,
        "xd_m_s": xd,
        "xdd_m_s2": xdd,
        "f_N": f,
        "x_true_m": traj.x.copy(),
        "f_true_N": traj.f_applied.copy(),
        "f_env_N": traj.f_env.copy(),
    }
    if "phase" in traj.info:
        ch["phase"] = np.asarray(traj.info["phase"], dtype=np.int64)
    return ch


def synthesize_demos(
    world: SculptWorld,
    task: SculptTaskParams,
    demonstrator: DemonstratorParams,
    sensors: SensorParams,
    seed: int,
) -> list[Demo]:
    """Record ``task.n_demos`` demonstrations, deterministic per ``seed``.

    Demo ``k`` uses ``numpy.random.default_rng([seed, k])``, so adding a demo
    does not change the others.
    """
    demos = []
    dt = world.device.dt_s
    for k in range(task.n_demos):
        rng = np.random.default_rng([int(seed), k])
        speed = max(0.5, 1.0 + demonstrator.speed_jitter * rng.standard_normal())
        depth = task.depths_m[k] * max(0.5, 1.0 + demonstrator.depth_jitter * rng.standard_normal())
        plan = plan_engraving(
            depth,
            task.insertion_speeds_m_s[k] * speed,
            task.parallel_length_m,
            task.parallel_speeds_m_s[k] * speed,
            demonstrator.dwell_s,
            dt,
        )
        traj = demonstrate(world, plan, demonstrator, rng, label=f"demonstration {k + 1} (seed {seed})")
        ch = sense(traj, sensors, rng, dt)
        ch["x_des_m"] = plan[1]
        meta = {
            "seed": int(seed),
            "demo_index": k,
            "depth_m": float(depth),
            "insertion_speed_m_s": float(task.insertion_speeds_m_s[k] * speed),
            "parallel_speed_m_s": float(task.parallel_speeds_m_s[k] * speed),
            "parallel_length_m": float(task.parallel_length_m),
            "dt_s": dt,
        }
        demos.append(Demo(kind="sculpt", channels=ch, meta=meta).validate())
    return demos
