"""Speed benchmark of the PyBullet worlds (issue 6): steps/s and wall time of one episode.

Run: ``.venv/bin/python benchmarks/sim_worlds.py [--quick] [--json out.json] [--before REV]``

``--before REV`` also runs every case on git revision ``REV`` (checked out once
into a worktree under ``/tmp``), interleaved with the current tree in the same
run, and prints the speed ratio after/before per case.

For every world it builds the scene (including the seeded crumple / settle),
renders the initial cloud, runs the scripted teacher's full episode and
reports build time, episode physics steps, steps per second, episode wall
time and the task metric before and after. Step rates on a shared 2-core VM
fluctuate by +-40 % with background load (measured on this VM): run it alone,
or compare against a baseline in the same run (``--before``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from lfd.sim import deformable
from lfd.sim.world import execute_plan

CASES = [
    ("rope", {"length_m": 1.30}, "loop_diameter_m"),
    ("rope", {"length_m": 1.60}, "loop_diameter_m"),
    ("rope", {"length_m": 2.00}, "loop_diameter_m"),
    ("rope", {"length_m": 1.30, "mode": "panda"}, "loop_diameter_m"),
    ("pipe", {}, "tension_N"),
    ("whiteboard", {}, "erased_fraction"),
    ("towel", {"width_m": 0.68, "height_m": 0.42}, "coverage"),
    ("towel", {"width_m": 0.76, "height_m": 0.45}, "coverage"),
    ("towel", {"width_m": 0.90, "height_m": 0.42}, "coverage"),
    ("whiteboard", {"mode": "panda"}, "erased_fraction"),
    ("towel", {"width_m": 0.68, "height_m": 0.42, "mode": "panda"}, "coverage"),
]
QUICK = [CASES[0], CASES[4], CASES[5], CASES[6]]


def run_case(task: str, params: dict, metric: str, seed: int = 0) -> dict:
    t0 = time.perf_counter()
    world = deformable.make_world(task, params, seed)
    t_build = time.perf_counter() - t0
    try:
        t1 = time.perf_counter()
        world.cloud()
        t_cloud = time.perf_counter() - t1
        before = world.metrics()[metric]
        plan = deformable.teacher_plan(
            task, world, seed, {k: v for k, v in params.items() if k in deformable.TASKS[task].teacher_defaults}
        )
        _, info = execute_plan(world, plan)
        after = world.metrics()[metric]
    finally:
        world.close()
    return {
        "task": task,
        "params": params,
        "build_s": round(t_build, 2),
        "cloud_s": round(t_cloud, 3),
        "sim_s": round(plan.duration_s, 2),
        "steps": info["steps"],
        "steps_per_s": round(info["steps_per_s"]),
        "episode_wall_s": round(info["wall_s"], 2),
        "total_wall_s": round(time.perf_counter() - t0, 2),
        "metric": metric,
        "before": round(before, 4),
        "after": round(after, 4),
    }


REPO = Path(__file__).resolve().parents[1]


def _worktree(rev: str) -> Path:
    """A worktree of ``rev`` under /tmp (made once)."""
    sha = subprocess.run(
        ["git", "rev-parse", "--short", rev], cwd=REPO, check=True, capture_output=True, text=True
    ).stdout.strip()
    path = Path(f"/tmp/lfd-bench-{sha}")
    if not path.exists():
        subprocess.run(
            ["git", "worktree", "add", "--detach", str(path), sha], cwd=REPO, check=True, capture_output=True
        )
    return path


def run_case_in(tree: Path, case) -> dict:
    """:func:`run_case` in a fresh interpreter importing ``lfd`` from ``tree``."""
    code = (
        f"import json, sys; sys.path.insert(0, {str(tree)!r}); sys.path.insert(1, {str(REPO / 'benchmarks')!r}); "
        f"import sim_worlds; print('RESULT' + json.dumps(sim_worlds.run_case(*{json.dumps(case)!s})))"
    )
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True, check=True)
    line = [x for x in out.stdout.splitlines() if x.startswith("RESULT")][-1]
    return json.loads(line[len("RESULT") :])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one case per world")
    ap.add_argument("--json", help="write the results to this JSON file")
    ap.add_argument("--before", metavar="REV", help="also run every case on this git revision and print ratios")
    args = ap.parse_args()
    cases = QUICK if args.quick else CASES
    if args.before:
        tree = _worktree(args.before)
        print(f"before: {args.before} ({tree}); after: the working tree. Cases alternate before/after.")
        print("speed = simulated s per wall s of the teacher's episode (the worlds' time steps may differ)")
        print(
            f"{'task':<11}{'params':<40}{'steps/s before':>15}{'after':>7}{'speed before':>13}{'after':>7}{'ratio':>7}"
            "  metric before -> after (old world | new world)"
        )
        rows = []
        for c in cases:
            b = run_case_in(tree, list(c))
            a = run_case_in(REPO, list(c))
            sb = b["sim_s"] / max(b["episode_wall_s"], 1e-9)
            sa = a["sim_s"] / max(a["episode_wall_s"], 1e-9)
            ratio = sa / sb
            rows.append({"before": b, "after": a, "ratio": ratio})
            print(
                f"{c[0]:<11}{json.dumps(c[1]):<40}{b['steps_per_s']:>15}{a['steps_per_s']:>7}{sb:>13.3f}{sa:>7.3f}"
                f"{ratio:>7.2f}  {c[2]} {b['before']} -> {b['after']} | {a['before']} -> {a['after']}",
                flush=True,
            )
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(rows, fh, indent=2)
        return
    rows = [run_case(*c) for c in cases]
    wp = max(len(json.dumps(r["params"])) for r in rows) + 2
    hdr = f"{'task':<11}{'params':<{wp}}{'build s':>8}{'steps':>7}{'steps/s':>9}{'episode s':>10}{'total s':>8}  metric"
    print(hdr)
    for r in rows:
        print(
            f"{r['task']:<11}{json.dumps(r['params']):<{wp}}{r['build_s']:>8}{r['steps']:>7}{r['steps_per_s']:>9}"
            f"{r['episode_wall_s']:>10}{r['total_wall_s']:>8}  {r['metric']} {r['before']} -> {r['after']}"
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
