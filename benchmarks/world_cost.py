"""Cost of each PyBullet world per simulated second against its resolution knobs (issue #20, item 3).

Run: ``nice -n 10 .venv/bin/python benchmarks/world_cost.py [--quick] [--duration 0.5]``

For every world (rope, pipe, towel, whiteboard) and every setting of its resolution knobs (the
defaults, then cheaper alternatives), it builds the world without its settle (``settle_s=0``; the
towel flat, ``crumple=False``, whose constructor always settles 0.2 s) and times
``world.settle(duration)`` (the robot holds its pose, physics steps; :meth:`lfd.sim.world.World.settle`)
with :func:`time.process_time`: CPU seconds per simulated second, the fastest of ``--repeats`` (3;
1 with ``--quick``) timings on freshly built worlds (a shared machine's load only adds time). The
default is timed again at the end of each world (``default (again)``), which shows the drift of a
shared machine within the run. A setting that diverges while timed is timed up to its divergence.

For every setting it also measures the fidelity quantity the world's docstring chose the default
for, with the probe of the tests where there is one:

* rope (:mod:`lfd.sim.rope`, substeps = 4 "for the chain's stretch under a 150 N pull"): the probe of
  ``tests/test_rope_physics.py::test_rope_pulled_with_150_N_keeps_its_length``, re-implemented here
  on a 1.6 m straight rope in the floating mode (as the test): one end fixed, 150 N ramped on the
  other over 0.3 s, 1.5 s; bound: length stretch < 5 % and every joint gap < (max_stretch_ratio - 1)
  * segment_m (the test's two asserts).
* pipe (:mod:`lfd.sim.pipe`, "the rope model, time step ... are those of RopeWorld"): the probe of
  ``tests/test_sim_worlds.py::test_pipe_worlds_of_the_default_demos_settle`` on the timed world
  itself (after the settle, stretch ratio < 1.05 and the rope still on the pipe) and the rope's
  150 N pull probe above with the pipe's setting (its chain is the rope's); bound: all of them.
* towel (:mod:`lfd.sim.towel`, spacing 4 cm and dt 1 ms "for tensile stiffness": at 3 cm / 2 ms an
  edge next to a pinch stretched 2.0-2.5x, "which the divergence check rightly refuses", "measured on
  the teacher's demos of seeds 0 and 4"; below 1.5x at 4 cm / 1 ms): no test pulls the cloth, so the
  docstring's own measurement is repeated: the seeded crumpled towel (``mode="panda"``), the
  teacher's straightening plan (:func:`lfd.sim.towel.towel_teacher_plan`, the arms parked for it)
  executed by Cartesian impedance (:func:`lfd.sim.world.execute_plan`, the stiff arm of the
  docstring), seeds 0 and 4 (seed 0 only with ``--quick``); the largest edge stretch ratio of the
  mesh at every world check (as :meth:`TowelWorld.check`) and the coverage after. Bound: below 2.0
  (``max_stretch_ratio``, where the world refuses the episode), no slip, no divergence in the crumple.
  The docstring's 1.5x is printed in the table, not used as the bound: today's defaults exceed it
  on this probe. A last row (3 cm / 2 ms, the docstring's refused setting) checks that the probe
  finds what the docstring found.
* whiteboard (:mod:`lfd.sim.whiteboard`, 1 ms and 20 iterations): the probe of
  ``tests/test_sim_worlds.py::test_whiteboard_builds_presses_and_is_stable`` (floating mode, as the
  test): press with 6 N for 1.5 s; bound: mean normal force after 1 s within 6 +- 0.3 N and the
  eraser flat (|q.q0| - 1 < 1e-4).

Task metric (the issue's "task metrics stay within the seeds' spread"): for the default and every
alternative that keeps its bound and saves at least 10 % CPU, the teacher's demonstration (Panda,
kinesthetic replay in joint space, as ``lfd.sim.deformable.synthesize``) of scenes 0-4, and the task
metric after it (rope ``loop_diameter_m``, pipe ``slack_m``, whiteboard ``erased_fraction``); an
alternative is ``within`` if its mean differs from the default's by at most the default's standard
deviation over the seeds (the same scenes, so the difference is paired). The towel's coverage after
its probe episodes is printed in its fidelity column instead. Skipped with ``--quick``/``--no-task``.

The timing runs in ``mode="panda"`` (the studies' mode, ``conf/task/*.yaml``); the probes in the
mode of the test they copy. CPU times on a shared 2-core VM drift by tens of percent; run it alone
under ``nice`` and compare ratios within one run.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time

import numpy as np
import pybullet as p

from lfd.sim.errors import SimulationDiverged
from lfd.sim.params import BOARD_RANGES, PIPE_RANGES, ROPE_RANGES, TOWEL_RANGES, check_ranges

ROPE_LEN_M = 1.6


def _in_range(params: dict, ranges: dict) -> bool:
    try:
        check_ranges(params, ranges)
        return True
    except ValueError:
        return False


# ------------------------------------------------------------------------------------ timing
def _time_settle(world, duration_s: float) -> tuple[float, str]:
    t0 = time.process_time()
    err = ""
    try:
        world.settle(duration_s)
    except SimulationDiverged as e:
        what = re.search(r"[0-9.]+x", str(e))
        err = f"diverged in the timed settle ({what.group(0) if what else str(e)[:24]})"
    return (time.process_time() - t0) / duration_s, err


def time_rope(params: dict, duration_s: float):
    from lfd.sim.rope import RopeWorld

    with RopeWorld({**params, "mode": "panda", "length_m": ROPE_LEN_M, "settle_s": 0.0}, seed=0) as w:
        return _time_settle(w, duration_s)


def time_pipe(params: dict, duration_s: float):
    from lfd.sim.pipe import PipeWorld

    with PipeWorld({**params, "mode": "panda", "settle_s": 0.0}, seed=0) as w:
        cost, err = _time_settle(w, duration_s)
        if err:
            return cost, err, None
        m = w.metrics()
        ratio = w.stretch_ratio()
        fid = {"text": f"stretch {ratio:.3f}, on_pipe {int(m['on_pipe'])}", "ok": ratio < 1.05 and m["on_pipe"] == 1}
        return cost, err, fid


def time_towel(params: dict, duration_s: float):
    from lfd.sim.towel import TowelWorld

    with TowelWorld({**params, "mode": "panda", "crumple": False}, seed=0) as w:
        return _time_settle(w, duration_s)


def time_board(params: dict, duration_s: float):
    from lfd.sim.whiteboard import WhiteboardWorld

    with WhiteboardWorld({**params, "mode": "panda"}, seed=0) as w:
        return _time_settle(w, duration_s)


# ------------------------------------------------------------------------------------ probes
def _tip(world, seg, sign):
    x, q = p.getBasePositionAndOrientation(world.segments[seg], physicsClientId=world.cid)
    R = np.asarray(p.getMatrixFromQuaternion(q)).reshape(3, 3)
    return np.asarray(x) + sign * R[:, 2] * world.L / 2


def probe_rope(params: dict) -> dict:
    """tests/test_rope_physics.py::test_rope_pulled_with_150_N_keeps_its_length, 1.6 m, any dt."""
    from lfd.sim.rope import RopeWorld

    w = RopeWorld({**params, "length_m": ROPE_LEN_M, "settle_s": 0.1}, seed=0, build_knot=False)
    try:
        L0 = w.metrics()["length_m"]
        cid = w.cid
        fix = p.createConstraint(
            w.segments[0],
            -1,
            -1,
            -1,
            p.JOINT_POINT2POINT,
            [0, 0, 0],
            [0, 0, -w.L / 2],
            _tip(w, 0, -1).tolist(),
            physicsClientId=cid,
        )
        p.changeConstraint(fix, maxForce=1e4, physicsClientId=cid)
        axis = _tip(w, len(w.segments) - 1, 1) - _tip(w, 0, -1)
        axis[2] = 0
        axis /= np.linalg.norm(axis)
        worst_gap, worst_len, F = 0.0, 0.0, 150.0
        hold = w.robot.ee_pose()[0]
        n = int(round(1.5 / w.dt))
        ramp = int(round(0.3 / w.dt))
        every = max(1, int(round(0.05 / w.dt)))
        for i in range(n):
            f = F * min(1.0, i / ramp)
            tip = _tip(w, len(w.segments) - 1, 1)
            p.applyExternalForce(
                w.segments[-1], -1, (f * axis).tolist(), tip.tolist(), p.WORLD_FRAME, physicsClientId=cid
            )
            w.robot.step(hold, np.zeros((2, 3)), np.zeros((2, 3)), 1500.0, 200.0)
            if i % every == 0 or i == n - 1:
                nd = w.nodes()
                if not np.all(np.isfinite(nd)):
                    return {"text": "NaN", "ok": False}
                worst_len = max(worst_len, float(np.linalg.norm(np.diff(nd, axis=0), axis=1).sum()) / L0 - 1)
                worst_gap = max(worst_gap, (w.stretch_ratio() - 1) * w.L)
        gap_max = (w.params["max_stretch_ratio"] - 1) * w.L
        return {
            "text": f"stretch {100 * worst_len:.2f} %, gap {1e3 * worst_gap:.1f}/{1e3 * gap_max:.0f} mm",
            "ok": worst_len < 0.05 and worst_gap < gap_max,
        }
    finally:
        w.close()


TOWEL_SEEDS = (0, 4)


def probe_towel(params: dict, seeds=TOWEL_SEEDS) -> dict:
    """Largest edge stretch over the teacher's straightening demos (Panda, Cartesian impedance), seeds 0 and 4."""
    from lfd.sim.towel import TowelWorld, towel_teacher_plan
    from lfd.sim.world import execute_plan

    worst, cov, notes = [], [], []
    for seed in seeds:
        peak = [1.0]
        try:
            w = TowelWorld({**params, "mode": "panda"}, seed=seed)  # the seeded crumple (drape and settle)
        except SimulationDiverged:
            notes.append(f"s{seed} diverged in the crumple")
            continue
        try:
            check = w.check

            def watched(w=w, check=check, peak=peak):  # the world's own check, every check_every steps
                x = w.nodes()
                e = w.edges
                peak[0] = max(peak[0], float((np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1) / w.rest_len).max()))
                check()

            w.check = watched
            plan = towel_teacher_plan(w, seed)
            w.park_for_plan(plan.pos_m)
            execute_plan(w, plan)
            m = w.metrics()
            worst.append(peak[0])
            cov.append(m["coverage"])
            if m["slipped"]:
                notes.append(f"s{seed} slipped")
        except SimulationDiverged:
            notes.append(f"s{seed} refused at {peak[0]:.2f}x")
        finally:
            w.close()
    text = (
        "stretch " + "/".join(f"{x:.2f}" for x in worst) + "x, cov " + "/".join(f"{c:.2f}" for c in cov)
        if worst
        else ""
    )
    text = "; ".join([t for t in [text] + notes if t])
    return {"text": text, "ok": not notes and len(worst) == len(seeds) and max(worst) < 2.0}


def probe_board(params: dict) -> dict:
    """tests/test_sim_worlds.py::test_whiteboard_builds_presses_and_is_stable (1.5 s at any dt)."""
    from lfd.sim.whiteboard import WhiteboardWorld

    with WhiteboardWorld({**params, "mode": "floating"}, seed=0) as w:
        pos, quat0 = w.robot.ee_pose()
        target = np.array([[pos[0, 0], pos[0, 1], w.eraser_half[2]]])
        fns = []
        n = int(round(1.5 / w.dt))
        try:
            for i in range(n):
                w.robot.step(target, np.zeros((1, 3)), np.array([[0, 0, -6.0]]), np.diag([1500, 1500, 100.0]), 20.0)
                w.post_step(i)
                if i * w.dt > 1.0:
                    fns.append(w.normal_force())
            w.check()
        except SimulationDiverged as ex:
            return {"text": f"diverged ({str(ex)[:40]})", "ok": False}
        _, quat = w.robot.ee_pose()
        fn = float(np.mean(fns))
        tilt = abs(abs(quat[0] @ quat0[0]) - 1)
        return {"text": f"Fn {fn:.2f} N (6 +- 0.3), tilt {tilt:.1e}", "ok": abs(fn - 6.0) <= 0.3 and tilt < 1e-4}


# ------------------------------------------------------------------------------------ task metric
#: world -> (task metric of the teacher's episode, extra world params): the metric the studies report.
TASK_METRIC = {
    "rope": ("loop_diameter_m", {"length_m": ROPE_LEN_M}),
    "pipe": ("slack_m", {}),
    "whiteboard": ("erased_fraction", {}),
}
TASK_SEEDS = (0, 1, 2, 3, 4)


def task_episode(world: str, params: dict, seed: int) -> float:
    """The teacher's demonstration of scene ``seed`` as ``deformable.synthesize`` runs it on the Pandas
    (kinesthetic replay in joint space), returning the task metric after it."""
    from lfd.sim import deformable
    from lfd.sim.joint_execution import execute_joint_plan

    metric, extra = TASK_METRIC[world]
    prm = {**extra, **params, "mode": "panda"}
    with deformable.make_world(world, prm, seed) as w:
        plan = deformable.teacher_plan(world, w, seed, {})
        _, info = execute_joint_plan(w, plan)
        if info["unreachable"]:
            return math.nan
        return float(w.metrics()[metric])


# ------------------------------------------------------------------------------------ cases
#: world -> (ranges, [(label, params)]): the default first, cheaper alternatives after.
WORLDS = {
    "rope": (
        ROPE_RANGES,
        [
            ("default (substeps 4, iter 20, seg 2 cm)", {}),
            ("substeps 3", {"substeps": 3}),
            ("substeps 2", {"substeps": 2}),
            ("substeps 1", {"substeps": 1}),
            ("solver_iterations 15", {"solver_iterations": 15}),
            ("solver_iterations 10", {"solver_iterations": 10}),
            ("solver_iterations 5", {"solver_iterations": 5}),
            ("segment_m 0.025", {"segment_m": 0.025}),
            ("segment_m 0.03", {"segment_m": 0.03}),
        ],
    ),
    "pipe": (
        PIPE_RANGES,
        [
            ("default (substeps 4, iter 20, dt 1 ms)", {}),
            ("substeps 2", {"substeps": 2}),
            ("substeps 3", {"substeps": 3}),
            ("solver_iterations 10", {"solver_iterations": 10}),
            ("dt_s 2e-3", {"dt_s": 2e-3}),
        ],
    ),
    "towel": (
        TOWEL_RANGES,
        [
            ("default (spacing 4 cm, iter 20, dt 1 ms)", {}),
            ("spacing_m 0.05", {"spacing_m": 0.05}),
            ("spacing_m 0.06", {"spacing_m": 0.06}),
            ("solver_iterations 10", {"solver_iterations": 10}),
            ("dt_s 1.5e-3", {"dt_s": 1.5e-3}),
            ("control: spacing 0.03 + dt 2e-3 (refused)", {"spacing_m": 0.03, "dt_s": 2e-3}),
        ],
    ),
    "whiteboard": (
        BOARD_RANGES,
        [
            ("default (iter 20, dt 1 ms)", {}),
            ("solver_iterations 10", {"solver_iterations": 10}),
            ("solver_iterations 5", {"solver_iterations": 5}),
            ("dt_s 2e-3", {"dt_s": 2e-3}),
        ],
    ),
}
TIMERS = {"rope": time_rope, "pipe": time_pipe, "towel": time_towel, "whiteboard": time_board}
PROBES = {"rope": probe_rope, "towel": probe_towel, "whiteboard": probe_board}


def run_setting(
    world: str, params: dict, duration_s: float, probe: bool = True, quick: bool = False, repeats: int = 3
) -> dict:
    outs = [TIMERS[world](params, duration_s) for _ in range(max(1, repeats))]  # fresh world each time
    out = min(outs, key=lambda o: o[0])  # the least disturbed run: the others' load only adds time
    if world == "pipe":
        cost, err, fid = out
        if not probe:
            fid = None
        if probe and not err:  # the pipe's rope is the rope world's chain: its 150 N pull probe too
            pull = probe_rope(params)
            fid = {"text": f"{fid['text']}; 150 N: {pull['text'].split(',')[0]}", "ok": fid["ok"] and pull["ok"]}
    else:
        (cost, err), fid = out, None
        if probe and not err:
            fid = PROBES[world](params, seeds=TOWEL_SEEDS[:1]) if world == "towel" and quick else PROBES[world](params)
    if err:
        fid = {"text": err, "ok": False}
    return {"cost": cost, "fid": fid}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the default and one alternative per world, no task metric")
    ap.add_argument("--duration", type=float, default=0.5, help="simulated seconds timed per setting")
    ap.add_argument("--worlds", default=",".join(WORLDS), help="comma-separated subset of " + ",".join(WORLDS))
    ap.add_argument(
        "--repeats",
        type=int,
        default=None,
        help="timings per setting (fresh world each), the fastest counts; 3, or 1 with --quick",
    )
    ap.add_argument("--no-task", action="store_true", help="skip the task-metric episodes")
    args = ap.parse_args(argv)
    if args.repeats is None:
        args.repeats = 1 if args.quick else 3
    t_all = time.perf_counter()
    keep = []
    hdr = f"{'world':<11} {'setting':<42} {'CPU s/sim s':>11} {'x default':>9}  {'fidelity':<40} {'bound'}"
    print(hdr)
    print("-" * len(hdr))
    for world in args.worlds.split(","):
        ranges, cases = WORLDS[world]
        if args.quick:
            cases = cases[:2]
        base = None
        for label, params in cases + [("default (again)", {})]:
            if not _in_range(params, ranges):
                print(f"{world:<11} {label:<42} {'outside ' + world + ' ranges, skipped'}")
                continue
            again = label == "default (again)"
            r = run_setting(world, params, args.duration, probe=not again, quick=args.quick, repeats=args.repeats)
            if base is None:
                base = r["cost"]
            fid = r["fid"] or {"text": "(probe as the first default)", "ok": None}
            ok = {True: "within", False: "BROKEN", None: ""}[fid["ok"]]
            line = f"{world:<11} {label:<42} {r['cost']:>11.2f} {r['cost'] / base:>9.2f}  {fid['text']:<40} {ok}"
            print(line, flush=True)
            if not again and (label.startswith("default") or (fid["ok"] and r["cost"] / base < 0.9)):
                keep.append((world, label, params))
    alt = {w for w, label, _ in keep if not label.startswith("default")}
    keep = [k for k in keep if k[0] in alt]  # only worlds with a cheaper setting that kept its bound
    if not (args.no_task or args.quick) and keep:
        seeds = TASK_SEEDS
        print(
            f"\n# task metric after the teacher's episode (Panda, joint-space replay), seeds {seeds}: the default "
            "and every alternative that keeps its bound and saves >= 10 % CPU"
        )
        print(f"{'world':<11} {'setting':<42} {'metric':<16} {'per seed':<24} {'mean':>7} {'d mean':>7} {'seed sd':>7}")
        ref = {}
        for world, label, params in keep:
            if world not in TASK_METRIC:
                continue
            vals = np.array([task_episode(world, params, s) for s in seeds])
            if label.startswith("default"):
                ref[world] = vals
            d = vals.mean() - ref[world].mean()
            sd = float(ref[world].std(ddof=1)) if len(seeds) > 1 else math.nan
            verdict = "" if label.startswith("default") else ("within" if abs(d) <= sd else "OUTSIDE")
            print(
                f"{world:<11} {label:<42} {TASK_METRIC[world][0]:<16} {' '.join(f'{v:.3f}' for v in vals):<24} "
                f"{vals.mean():>7.3f} {d:>+7.3f} {sd:>7.3f}  {verdict}",
                flush=True,
            )
    print(f"# total wall time {time.perf_counter() - t_all:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
