"""Quick speed check (issue 20): one short cell per deformable world and one sculpting cell,
as ratios against the numbers recorded in ``benchmarks/reference_quick.json``.

Run (on demand, not in the test suite; about a minute on the 2-core VM)::

    .venv/bin/python benchmarks/quick.py            # print current / reference ratios
    .venv/bin/python benchmarks/quick.py --record   # (re)write benchmarks/reference_quick.json
    .venv/bin/python benchmarks/quick.py --only sculpt [--record]   # some cases (--record updates only them)

Cases, each with the workflow's own configuration (``conf/task/<task>.yaml`` composed by Hydra,
so the worlds run on the Pandas as the studies do):

* ``whiteboard``, ``towel``: the scripted teacher's full episode of the demo scene
  (``benchmarks/sim_worlds.py``'s :func:`run_case`: build + settle, cloud, episode), the
  work of one demonstration.
* ``rope``, ``pipe``: on the Pandas they step at only ~300-400 steps/s (rope: 4 solver
  sub-steps per 1 ms step), so their full episodes alone would take most of the minute; only the
  first ``STEPS`` = 3000 physics steps of the teacher's episode are timed (after the build and
  the cloud, which are in the wall and CPU seconds); the row says so.
* ``sculpt``: one sculpting cell end to end with the real stage functions in a temporary
  results directory, MLflow off: synthesise seed 0's demos, align them, fit ``method=lr`` and
  run ``generalize`` of ``study=sculpt_interp`` (its one plan), then time the device alone on
  that plan (steps/s: the fastest of ``DEVICE_REPEATS`` runs, one run being ~0.05 s).

For each case it prints physics (device) steps, steps/s, wall seconds and CPU seconds, and the
ratios current / reference: steps/s below 1 or seconds above 1 mean slower. Wall-clock numbers
on a shared 2-core VM swing by +-40 % with background load (the load average is printed and
recorded); the CPU-seconds ratio is the steadier one. Exit status 0 whatever the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

import sim_worlds  # noqa: E402  (benchmarks/sim_worlds.py: run_case)

from lfd.sim import deformable  # noqa: E402
from lfd.sim.world import execute_plan  # noqa: E402

REFERENCE = HERE / "reference_quick.json"
STEPS = 3000  # physics steps timed in the rope and pipe worlds
DEVICE_REPEATS = 7  # runs of the sculpting device on the plan; the fastest counts
# (name, task, metric, physics steps or None for the full teacher episode)
WORLDS = [
    ("rope", "rope", "loop_diameter_m", STEPS),
    ("pipe", "pipe", "tension_N", STEPS),
    ("whiteboard", "whiteboard", "erased_fraction", None),
    ("towel", "towel", "coverage", None),
]


def compose(overrides: list[str]):
    """The workflow's composed Hydra config for ``overrides``."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from lfd.config import CONF_DIR, register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra_compose(config_name="config", overrides=overrides)


def task_params(task: str) -> dict:
    from omegaconf import OmegaConf

    return OmegaConf.to_container(compose([f"task={task}"]).task.params, resolve=True)


def _steps_case(task: str, params: dict, n_steps: int, seed: int = 0) -> dict:
    """Build the world, render its cloud, run the first ``n_steps`` steps of the teacher's plan."""
    t0 = time.perf_counter()
    world = deformable.make_world(task, params, seed)
    t_build = time.perf_counter() - t0
    try:
        world.cloud()
        plan = deformable.teacher_plan(
            task, world, seed, {k: v for k, v in params.items() if k in deformable.TASKS[task].teacher_defaults}
        )
        n = min(n_steps, int(round(plan.duration_s / world.dt)) + 1)
        _, info = execute_plan(world, plan.sample(np.arange(n) * world.dt))
    finally:
        world.close()
    return {
        "build_s": round(t_build, 2),
        "steps": info["steps"],
        "steps_per_s": info["steps_per_s"],
        "episode_of_s": round(plan.duration_s, 2),
    }


def world_case(name: str, task: str, metric: str, n_steps: int | None) -> dict:
    params = task_params(task)
    t0, c0 = time.perf_counter(), time.process_time()
    if n_steps is None:
        r = sim_worlds.run_case(task, params, metric)
        what = f"teacher episode ({r['sim_s']:g} s simulated)"
        res = {"steps": r["steps"], "steps_per_s": r["steps_per_s"], "build_s": r["build_s"]}
    else:
        r = _steps_case(task, params, n_steps)
        what = f"first {r['steps']} steps of the {r['episode_of_s']:g} s episode"
        res = {"steps": r["steps"], "steps_per_s": r["steps_per_s"], "build_s": r["build_s"]}
    res.update({"what": what, "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0})
    return res


def sculpt_case() -> dict:
    """One sculpting cell (synth, align, fit, generalize) with the real stages; then the device alone."""
    from lfd.config import validate
    from lfd.experiments.sculpt_generalize import make_plan
    from lfd.stages import sculpt as st
    from lfd.stages import sculpt_generalize as sg

    with tempfile.TemporaryDirectory(prefix="lfd-quick-") as tmp:
        cfg = compose(
            ["task=sculpt", "study=sculpt_interp", "method=lr", "tracking=off", "seed=0", f"results_dir={tmp}"]
        )
        c = validate(cfg)
        t0, c0 = time.perf_counter(), time.process_time()
        phases = {}
        for name, fn in (
            ("synth", st.synth_sculpt),
            ("align", st.align),
            ("fit", sg.fit_policy_stage),
            ("generalize", sg.generalize),
        ):
            t1 = time.perf_counter()
            fn(cfg, c)
            phases[name] = round(time.perf_counter() - t1, 2)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        # the device alone on the study's plan: steps/s
        pol = sg._load_policy(Path(cfg.paths.policy_dir) / "policy.pkl")
        ref = st.demo_paths(cfg.paths.demos_dir, c.task.n_demos)[-1]
        from lfd.data import load_demo

        demo = load_demo(ref, kind="sculpt")
        plan = make_plan(
            demo["t_s"],
            demo["x_m"],
            c.study.scales_n[0],
            c.study.scales_p[0],
            c.sim.device.dt_s,
            c.task.sensors.filter_cutoff_Hz,
        )
        world = st.sculpt_world(c)
        f = pol.predict(plan)
        dev = []
        for _ in range(DEVICE_REPEATS):  # one run is ~0.05 s: the fastest of a few
            t1 = time.perf_counter()
            traj = world.execute(plan.t, f)
            dev.append(time.perf_counter() - t1)
        dev_s = min(dev)
    steps = int(len(traj.t))
    return {
        "what": "cell sculpt_interp/method=lr,seed=0: " + ", ".join(f"{k} {v:g} s" for k, v in phases.items()),
        "steps": steps,
        "steps_per_s": steps / max(dev_s, 1e-9),
        "wall_s": wall,
        "cpu_s": cpu,
        "phases": phases,
    }


def git_revision() -> str:
    try:
        return subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=12"],
            cwd=REPO,
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _ratio(cur, ref) -> str:
    return f"{cur / ref:.2f}" if ref else "-"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--record", action="store_true", help=f"write the numbers of this run to {REFERENCE.relative_to(REPO)}"
    )
    ap.add_argument("--reference", default=str(REFERENCE), help="reference JSON (default: %(default)s)")
    ap.add_argument("--only", nargs="*", help="run only these cases (rope pipe whiteboard towel sculpt)")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    cases = {}
    t_all = time.perf_counter()
    for name, task, metric, n in WORLDS:
        if args.only and name not in args.only:
            continue
        cases[name] = world_case(name, task, metric, n)
        print(f"  {name}: {cases[name]['wall_s']:.1f} s", file=sys.stderr, flush=True)
    if not args.only or "sculpt" in args.only:
        cases["sculpt"] = sculpt_case()
        print(f"  sculpt: {cases['sculpt']['wall_s']:.1f} s", file=sys.stderr, flush=True)
    total = time.perf_counter() - t_all
    rec = {
        "git_revision": git_revision(),
        "date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "load_average_1min": round(load0, 2),
        "python": sys.version.split()[0],
        "steps_rope_pipe": STEPS,
        "total_wall_s": round(total, 1),
        "cases": {
            k: {kk: (round(vv, 3) if isinstance(vv, float) else vv) for kk, vv in v.items()} for k, v in cases.items()
        },
    }
    ref_path = Path(args.reference)
    ref = json.loads(ref_path.read_text()) if ref_path.exists() else None
    print(
        f"quick benchmark at {rec['git_revision']} ({rec['date']}, load average {load0:.2f}); "
        + (
            f"reference: {ref['git_revision']} ({ref['date']}, load average {ref['load_average_1min']})"
            if ref
            else f"no reference ({ref_path} missing: run with --record)"
        )
    )
    print("ratios = current / reference: steps/s < 1 or seconds > 1 means slower; CPU s is the steadier under load")
    hdr = (
        f"{'case':<11}{'steps':>7}{'steps/s':>9}{'wall s':>8}{'CPU s':>7}"
        f"{'ref steps/s':>12}{'ref wall s':>11}{'ref CPU s':>10}"
        f"{'steps/s ratio':>14}{'wall ratio':>11}{'CPU ratio':>10}  what"
    )
    print(hdr)
    for name, r in cases.items():
        rr = (ref or {}).get("cases", {}).get(name)
        refcols = (
            (
                f"{rr['steps_per_s']:>12.0f}{rr['wall_s']:>11.2f}{rr['cpu_s']:>10.2f}"
                f"{_ratio(r['steps_per_s'], rr['steps_per_s']):>14}{_ratio(r['wall_s'], rr['wall_s']):>11}"
                f"{_ratio(r['cpu_s'], rr['cpu_s']):>10}"
            )
            if rr
            else f"{'-':>12}{'-':>11}{'-':>10}{'-':>14}{'-':>11}{'-':>10}"
        )
        if rr and rr.get("steps") != r["steps"]:
            refcols += f"  (reference ran {rr.get('steps')} steps)"
        print(
            f"{name:<11}{r['steps']:>7}{r['steps_per_s']:>9.0f}{r['wall_s']:>8.2f}{r['cpu_s']:>7.2f}{refcols}  "
            f"{r['what']}"
        )
    print(f"total {total:.1f} s wall" + (f" (reference {ref['total_wall_s']} s)" if ref and not args.only else ""))
    if args.record:
        if args.only and ref:  # update only the cases run, keep the others' numbers
            rec = {
                **ref,
                "cases": {**ref["cases"], **rec["cases"]},
                "updated": {k: f"{rec['git_revision']} {rec['date']}" for k in rec["cases"]},
            }
        ref_path.write_text(json.dumps(rec, indent=2) + "\n")
        print(f"recorded {ref_path}" + (f" (cases {', '.join(cases)})" if args.only else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
