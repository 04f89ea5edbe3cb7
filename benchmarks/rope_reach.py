"""A tight knot's span on the simulated rope, and the parked Pandas' reach along the tails.

Run: ``nice -n 10 .venv/bin/python benchmarks/rope_reach.py [--lengths 1.3,2.0] [--seeds 0,1] [--no-pull]``

1. **Tight-knot span** (floating mode, :class:`lfd.sim.rope.RopeWorld`, the seeded scene): both
   grippers reach the rope ends in 0.5 s at the robot's default gains, close, and then pull the ends
   apart along the tails' directions (``nodes[0] - nodes[3]`` and ``nodes[-1] - nodes[-4]``) at
   ``--speed`` (5 cm/s) on a 300 N/m spring (critically damped for the 6.5 kg hand), lifting
   3 cm over the first 10 cm as the teacher does. Every 50 ms the rope's ``loop_diameter_m``,
   ``end_distance_m`` and ``tension_N`` are read (:func:`lfd.sim.rope.rope_metrics`). The tight
   span is the end-to-end distance when the tension first reaches 5 N (the knot has jammed; the
   rope's pull force of the teacher), printed with the span at 10 N and the loop's diameter then;
   the take-up is ``length - span``, in metres and rope diameters
   (:data:`lfd.sim.params.ROPE_TIGHT_KNOT_TAKEUP_DIAMETERS`).
2. **Reach** (panda mode, the placement of :meth:`lfd.sim.rope.RopeWorld.panda_bases`): the per-step
   IK of :func:`lfd.sim.joint_execution.joint_trajectory` (fingers down, no smoothing) follows each
   hand from its start pose to its rope end and then outward along its tail in 5 mm steps (the
   3 cm lift as above); the reach is how far out it stays within 1 cm. Printed with the placement's
   estimates (rope length seen in the cloud, hand travel ``s``, setback ``h``, margin ``m``) and the
   margin beyond the tight span ``length - c d`` (``c`` the take-up above): the reach per hand
   minus the travel that span needs.

Costs about 1-4 min per pulled rope (longer ropes take longer) on one core; the reach part a few
seconds per scene.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import pybullet as p

from lfd.sim.joint_execution import joint_trajectory
from lfd.sim.params import ROPE_TIGHT_KNOT_TAKEUP_DIAMETERS, critical_damping
from lfd.sim.pybullet_util import min_jerk
from lfd.sim.rope import RopeWorld


def tails(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rope ends (2, 3) m and their outward tail directions (2, 3) in the table plane."""
    ends = nodes[[0, -1]]
    o = ends - nodes[[3, -4]]
    o[:, 2] = 0.0
    return ends, o / np.linalg.norm(o, axis=1, keepdims=True)


def tight_span(
    length_m: float,
    seed: int,
    speed_m_s: float = 0.05,
    kp_N_m: float = 300.0,
    lift_m: float = 0.03,
    t_max_s: float = 40.0,
) -> dict:
    """Pull the ends of the seeded scene apart (floating grippers) and read the span when the knot jams."""
    w = RopeWorld({"length_m": length_m, "mode": "floating"}, seed=seed)
    try:
        ends, o = tails(w.nodes())
        d0 = float(np.linalg.norm(ends[1] - ends[0]))
        start, _ = w.robot.ee_pose()
        m = w.robot.mass
        k0 = 1500.0
        zero = np.zeros((2, 3))
        for i in range(700):  # reach in 0.5 s, then hold 0.2 s
            t = i * w.dt
            x = min_jerk(np.array([t]), 0.0, 0.5, start, ends)[0] if t <= 0.5 else ends
            w.robot.step(x, zero, zero, k0, critical_damping(k0, m))
            w.handle_slips()
            w.post_step(i)
        if not (w.grasp(0) and w.grasp(1)):
            raise RuntimeError(f"L={length_m} seed={seed}: a gripper missed its rope end")
        kv = critical_damping(kp_N_m, m)
        out: dict = {"length_m": length_m, "seed": seed, "d0_m": d0}
        for i in range(int(t_max_s / w.dt)):
            s = speed_m_s * i * w.dt
            x = ends + s * o + np.array([0.0, 0.0, lift_m]) * min(1.0, s / 0.1)
            w.robot.step(x, speed_m_s * o, zero, kp_N_m, kv)
            w.handle_slips()
            w.post_step(i)
            if i % w.check_every == 0:
                w.check()
            if i % 50:
                continue
            met = w.metrics()
            for f in (5.0, 10.0):
                if f"span_{f:g}N_m" not in out and met["tension_N"] >= f:
                    out[f"span_{f:g}N_m"] = met["end_distance_m"]
                    out[f"loop_{f:g}N_m"] = met["loop_diameter_m"]
            if "span_10N_m" in out or met["slipped"] or not math.isfinite(met["loop_diameter_m"]):
                break
        return out
    finally:
        w.close()


def reach(
    length_m: float, seed: int, tol_m: float = 0.01, step_m: float = 0.005, lift_m: float = 0.03, max_m: float = 1.5
) -> dict:
    """How far out along its tail each parked hand's IK stays within ``tol_m``, m."""
    w = RopeWorld({"length_m": length_m, "mode": "panda"}, seed=seed)
    try:
        ends, o = tails(w.nodes())
        start, _ = w.robot.ee_pose()
        q0, _ = w.robot.arms.joint_state()
        n_reach = 40
        a = np.linspace(0.0, 1.0, n_reach)[:, None, None]
        ds = np.arange(0.0, max_m, step_m)
        lift = np.array([0.0, 0.0, lift_m]) * np.clip(ds / 0.1, 0.0, 1.0)[:, None, None]
        pos = np.concatenate([start[None] + a * (ends - start)[None], ends[None] + ds[:, None, None] * o[None] + lift])
        down = np.asarray(p.getQuaternionFromEuler([math.pi, 0.0, 0.0]))
        _, info = joint_trajectory(
            w.robot.arms,
            pos,
            np.broadcast_to(down, pos.shape[:2] + (4,)),
            np.arange(len(pos), dtype=float),
            q0,
            tol_m=10.0,
            smooth_s=0.0,
            return_info=True,
        )
        err = info["fk_error_m"]
        out_m = []
        for k in range(2):
            bad = np.nonzero(err[n_reach:, k] > tol_m)[0]
            out_m.append(float(ds[bad[0] - 1]) if bad.size else float(ds[-1]))
        pl = w.panda_placement
        return {
            "length_m": length_m,
            "seed": seed,
            "d0_m": float(np.linalg.norm(ends[1] - ends[0])),
            "reach_err_m": float(err[:n_reach].max()),
            "out_m": out_m,
            **{k: pl[k] for k in ("rope_length_est_m", "hand_travel_m", "setback_m", "reach_margin_m")},
        }
    finally:
        w.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--lengths", default="1.2,1.3,1.45,1.6,1.8,2.0,2.25,2.5")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--speed", type=float, default=0.05, help="pull speed per hand, m/s")
    ap.add_argument("--no-pull", action="store_true", help="skip the tight-knot pull (part 1)")
    args = ap.parse_args()
    lengths = [float(v) for v in args.lengths.split(",")]
    seeds = [int(v) for v in args.seeds.split(",")]
    d = 2 * RopeWorld.defaults["radius_m"]
    if not args.no_pull:
        print("length_m seed  d0_m  span_5N_m  loop_5N_cm  span_10N_m  takeup_m  takeup_d  wall_s")
        for L in lengths:
            for s in seeds:
                t0 = time.perf_counter()
                r = tight_span(L, s, speed_m_s=args.speed)
                sp = r.get("span_5N_m", math.nan)
                print(
                    f"{L:8.2f} {s:4d} {r['d0_m']:.3f}  {sp:9.3f}  {100 * r.get('loop_5N_m', math.nan):10.2f}  "
                    f"{r.get('span_10N_m', math.nan):10.3f}  {L - sp:8.3f}  {(L - sp) / d:8.1f}  "
                    f"{time.perf_counter() - t0:6.0f}",
                    flush=True,
                )
    print(f"\nreach along the tails (take-up {ROPE_TIGHT_KNOT_TAKEUP_DIAMETERS} d):")
    print(
        "length_m seed  L_seen_m  travel_s_m  setback_h_m  margin_m  reach_arm0_m  reach_arm1_m  "
        "need_m  margin_tight_m  reach_err_mm"
    )
    for L in lengths:
        for s in seeds:
            r = reach(L, s)
            need = max(0.0, (L - ROPE_TIGHT_KNOT_TAKEUP_DIAMETERS * d - r["d0_m"]) / 2)
            print(
                f"{L:8.2f} {s:4d}  {r['rope_length_est_m']:8.3f}  {r['hand_travel_m']:10.3f}  "
                f"{r['setback_m']:11.3f}  {r['reach_margin_m']:8.3f}  {r['out_m'][0]:12.3f}  {r['out_m'][1]:12.3f}  "
                f"{need:6.3f}  {min(r['out_m']) - need:14.3f}  {1e3 * r['reach_err_m']:12.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
