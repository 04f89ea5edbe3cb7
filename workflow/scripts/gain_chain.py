"""The data gain K̂ = -Σ̂uq/Σ̂qq along the pull, step by step from the demos to the plan's input.

For a task (rope, pipe, towel stage straighten), a test scene and a set of seeds, prints a
markdown table: per seed and step of the chain (the demos in their own scenes, warped by
TPS-RPM before DTW, warped and DTW-aligned: the plan's input), per arm K̂ in the force-driven
window, the demos' pose spread along the pull and the spread of their outward force
(:mod:`lfd.experiments.gain_chain` defines every number). The demos are those
``python -m lfd synth task=<task> seed=<seed>`` wrote; the test scene is rendered as the warp
stage renders it.

    python workflow/scripts/gain_chain.py --task rope --scene length_m=1.6 --seeds 0 1 2
    python workflow/scripts/gain_chain.py --task rope --seeds 0 --dtw --diagnose \\
        --figure docs/figures/warped_ends_rope.png
    python workflow/scripts/gain_chain.py --task towel --scene width_m=0.68,height_m=0.42 --seeds 0

Options ``--results-dir`` (where the demos are; default ``results``), ``--registration
key=value`` (TPS-RPM arguments instead of the study's), ``--voxel-m`` (voxel size of the
clouds before registration instead of the study's), ``--windowed`` (K̂ of the temporally
windowed covariances too), ``--dtw`` (the DTW feature variants), ``--diagnose`` (the warp at
the object's ends, per demo).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from pathlib import Path

import numpy as np

STUDY = {"rope": "rope_tighten", "pipe": "rope_pipe", "towel": "towel_flatten"}
STAGE = {"rope": "tighten", "pipe": "wrap", "towel": "straighten"}


def _compose(task: str, study: str, seed: int, results_dir: str):
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from lfd.config import CONF_DIR, register_configs

    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(
        config_dir=os.environ.get("LFD_CONF_DIR", str(CONF_DIR)), version_base="1.3", job_name="gain_chain"
    ):
        return compose(
            config_name="config",
            overrides=[
                f"task={task}",
                f"study={study}",
                "method=ours",
                f"seed={seed}",
                f"results_dir={results_dir}",
                "tracking=off",
            ],
        )


def _value(v: str):
    try:
        return float(v) if any(c in v for c in ".e") else int(v)
    except ValueError:
        return v


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", choices=sorted(STUDY), default="rope")
    ap.add_argument("--scene", default=None, help="test scene, e.g. length_m=1.6 (default: the study's last scene)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--study", default=None, help="study whose registration and voxel size to use")
    ap.add_argument("--results-dir", default="results")
    ap.add_argument("--registration", nargs="*", default=None, metavar="KEY=VALUE")
    ap.add_argument("--voxel-m", type=float, default=None, help="voxel size of the clouds (default: the study's)")
    ap.add_argument("--windowed", action="store_true")
    ap.add_argument("--dtw", action="store_true")
    ap.add_argument("--diagnose", action="store_true")
    ap.add_argument("--figure", default=None, help="write the warped-ends figure of the first seed here")
    return ap


def _chain_of_seed(args, task: str, stage: str, study: str, seed: int):
    """The chain of one seed (:func:`lfd.experiments.gain_chain.chain_for_seed`), its test scene and
    what its steps took; None (said on stderr) when its demos are missing."""
    from omegaconf import OmegaConf

    import lfd.sim.deformable as sd
    from lfd.experiments.gain_chain import DTW_VARIANTS, chain_for_seed
    from lfd.paths import parse_scene
    from lfd.tasks import scene_seed

    cfg = _compose(task, study, seed, args.results_dir)
    scene = parse_scene(args.scene if args.scene is not None else list(cfg.study.scenes)[-1])
    params = {**OmegaConf.to_container(cfg.task.params, resolve=True), **scene}
    reg = (OmegaConf.to_container(cfg.study.params, resolve=True) or {}).get("registration") or {}
    if args.registration is not None:
        reg = {k: _value(v) for k, v in (kv.split("=", 1) for kv in args.registration)}
    sigma = float(cfg.method.params.sigma)
    ddir = Path(cfg.paths.demos_dir) / stage
    files = [ddir / f"demo_{k}.npz" for k in range(int(cfg.task.n_demos))]
    missing = [str(f) for f in files if not f.exists()]
    if missing:
        print(
            f"gain_chain: demo file(s) {missing} missing: run `python -m lfd synth task={task} "
            f"task.stage={stage} seed={seed} results_dir={args.results_dir}` first",
            file=sys.stderr,
        )
        return None
    demos = [sd.load_task_demo(f, task) for f in files]
    t0 = time.perf_counter()
    with sd.make_world(task, params, scene_seed(seed), stage) as world:
        cloud = world.cloud()
        ends = world.nodes()[[0, -1]] if task in ("rope", "pipe") else None
    t1 = time.perf_counter()
    r = chain_for_seed(
        demos,
        cloud,
        task,
        registration=reg,
        voxel_m=args.voxel_m if args.voxel_m is not None else cfg.study.voxel_m,
        sigma_s=sigma,
        dtw_variants=DTW_VARIANTS if args.dtw else {},
    )
    r.info["test_ends"] = ends
    timing = f"seed {seed}: test scene {t1 - t0:.0f} s, registration + warp + DTW {r.info['warp_and_align_s']:.0f} s"
    return r, scene, timing


def _write_figure(r, task: str, scene: dict, seed: int, path: str) -> None:
    """The warped-ends figure of one seed's chain (:func:`lfd.experiments.gain_chain.plot_warped_ends`)."""
    from lfd.experiments.gain_chain import plot_warped_ends
    from lfd.paths import scene_label
    from lfd.plots.sculpt import save_figure

    fig = plot_warped_ends(
        r,
        task,
        test_ends=r.info["test_ends"],
        title=f"{task} {scene_label(scene)}, seed {seed}: the "
        "demos warped into the test scene, and each demo's position vs force",
    )
    save_figure(fig, Path(path))
    print(f"wrote {path}")


def _print_tables(args, results: dict, task: str, stage: str, scene: dict) -> None:
    """The chain's tables (:func:`lfd.experiments.gain_chain.chain_table`) the options ask for."""
    from lfd.experiments.gain_chain import DTW_VARIANTS, chain_table, warp_end_diagnostics
    from lfd.paths import scene_label

    head = (
        f"{task}/{stage}, test scene {scene_label(scene)}, seeds {args.seeds}; cells: K̂ arm 0 / arm 1 "
        "[N/m] ± jackknife se; pos sd along the pull; force sd"
    )
    print(f"\n{head} (raw per-step covariances)\n")
    print(chain_table(results))
    if args.windowed:
        print("\nK̂ of the windowed covariances (Sec. VI-C, sigma of the method)\n")
        print(chain_table(results, windowed=True))
    print("\nfrom each demo's grasp point instead of absolute positions\n")
    print(chain_table(results, steps=("own rel", "warped rel")))
    if args.dtw:
        print("\nthe same warps, DTW-aligned on other features\n")
        print(chain_table(results, steps=["aligned"] + [f"aligned[{k}]" for k in DTW_VARIANTS if k != "q+u"]))
    if args.diagnose:
        import pandas as pd

        for seed, r in results.items():
            rows = warp_end_diagnostics(r, task, test_ends=r.info["test_ends"])
            print(f"\nseed {seed}: the warp at the ends (per demo and arm)\n")
            print(pd.DataFrame(rows).round(3).to_markdown(index=False))


def _print_windows(results: dict) -> None:
    """The force-driven windows of the plan's input, per seed and arm."""
    print("\nforce-driven windows of the plan's input (per arm: steps, mean outward force):")
    for seed, r in results.items():
        dt = float(np.median(np.diff(r.arrays["aligned_t"])))
        print(
            f"  seed {seed}: "
            + ", ".join(
                f"arm {a} {s.n_steps} steps = {s.n_steps * dt:.2f} s, ū {s.u_mean_N:.1f} N"
                for a, s in enumerate(r.steps["aligned"])
            )
        )


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    task, stage = args.task, STAGE[args.task]
    study = args.study or STUDY[task]
    results, timings = {}, []
    scene = None
    for seed in args.seeds:
        got = _chain_of_seed(args, task, stage, study, seed)
        if got is None:
            return 2
        results[seed], scene, timing = got
        timings.append(timing)
        if args.figure and seed == args.seeds[0]:
            _write_figure(results[seed], task, scene, seed, args.figure)
    _print_tables(args, results, task, stage, scene)
    _print_windows(results)
    print("\n" + "; ".join(timings))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
