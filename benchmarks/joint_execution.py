"""Benchmark of the joint-space execution (paper 001, Sec. VI-D) on the rope world with two Pandas.

Run: ``.venv/bin/python benchmarks/joint_execution.py [--seed 0] [--duration 4.0] [--json out.json]``

Reports, in one run on the same scene (``RopeWorld({"mode": "panda"}, seed)``,
rebuilt fresh for each controller):

* the wall time of :func:`lfd.sim.joint_execution.joint_trajectory` for the
  rope teacher's plan resampled to ``duration`` s at 10 ms (the teacher's
  plan is ~3.8 s; :meth:`ControllerPlan.sample` holds the end pose beyond it)
  and its max FK position error;
* physics steps/s of :func:`~lfd.sim.joint_execution.execute_joint_plan`
  (joint-space impedance) and of :func:`lfd.sim.world.execute_plan`
  (task-space impedance through :class:`~lfd.sim.robot.PandaTaskSpace`) on
  that plan, their ratio, and the knot's loop diameter after each.

Step rates on a shared 2-core VM fluctuate by +-40 % with background load:
run it alone.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from lfd.sim import deformable
from lfd.sim.joint_execution import execute_joint_plan, joint_plan, joint_trajectory
from lfd.sim.world import execute_plan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=4.0, help="plan duration in s (sampled at 10 ms)")
    ap.add_argument("--json", help="write the results to this JSON file")
    args = ap.parse_args()
    params = {"mode": "panda"}
    out: dict = {"seed": args.seed, "duration_s": args.duration, "plan_dt_s": 0.01}

    # task-space reference
    with deformable.make_world("rope", params, args.seed) as w:
        plan = deformable.teacher_plan("rope", w, args.seed)
        plan = plan.sample(np.arange(0.0, args.duration + 1e-9, 0.01))
        _, info_ts = execute_plan(w, plan)
        out["task_space_steps_per_s"] = round(info_ts["steps_per_s"], 1)
        out["task_space_loop_diameter_m"] = round(w.metrics()["loop_diameter_m"], 4)

    # joint space: IK trajectory optimisation, gains, execution
    with deformable.make_world("rope", params, args.seed) as w:
        arms = w.robot.arms
        q0, _ = arms.joint_state()
        quat = np.broadcast_to(w.robot.quat_des[None], (plan.t_s.size,) + w.robot.quat_des.shape)
        t0 = time.perf_counter()
        _, ik = joint_trajectory(arms, plan.pos_m, quat, plan.t_s, q0, return_info=True)
        out["joint_trajectory_s"] = round(time.perf_counter() - t0, 3)
        out["joint_trajectory_steps"] = int(plan.t_s.size)
        out["max_fk_error_m"] = float(f"{ik['max_fk_error_m']:.3g}")
        t0 = time.perf_counter()
        jp = joint_plan(w, plan)
        out["joint_plan_s"] = round(time.perf_counter() - t0, 3)
        _, info_js = execute_joint_plan(w, plan, jplan=jp)
        out["joint_space_steps_per_s"] = round(info_js["steps_per_s"], 1)
        out["joint_space_loop_diameter_m"] = round(w.metrics()["loop_diameter_m"], 4)
    out["steps"] = info_js["steps"]
    out["ratio_joint_over_task"] = round(info_js["steps_per_s"] / info_ts["steps_per_s"], 3)

    for k, v in out.items():
        print(f"{k:32s} {v}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
