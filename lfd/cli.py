"""Command line: ``python -m lfd <stage> [hydra overrides...]``.

Every stage is a Hydra app over the config tree in ``conf/``; all Hydra
features work (``--cfg job``, ``--help``, ``-m`` sweeps, launchers)::

    python -m lfd synth task=sculpt seed=1
    python -m lfd table1 seed=0 --cfg job
    python -m lfd synth -m seed=0,1,2
"""

from __future__ import annotations

import logging
import os
import signal
import sys
from pathlib import Path
from typing import Callable

log = logging.getLogger("lfd")

# One BLAS / OpenMP thread per process unless the caller chose otherwise, set before numpy loads:
# Snakemake gives every job its `threads` (1), and a stage run by hand must compute the numbers the
# workflow computes. (Measured: the same rope cell run with 2 OpenBLAS threads ended with a loop of
# 0.02968 m instead of 0.03011 m; the contact dynamics amplify the last-bit rounding differences.)
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

STAGES: dict[str, str] = {
    "init-tracking": "create the MLflow store, one experiment and parent run per study",
    "synth": "synthesise demonstrations of task=<name> for seed=<n>",
    "align": "DTW-align the demos of one seed to the reference demo",
    "table1": "fit the force policy on the aligned demos; Table I of one cell",
    "fit-policy": "CV-select and fit one method variant (method=..., seed=...) for the generalisation studies",
    "generalize": "execute a fitted policy on the plans of study=<name>; tracking errors E_n, E_p",
    "warp": "deformable tasks: register, warp and DTW-align the demos into a test scene (task=, scene=, seed=)",
    "execute": "deformable tasks: run one method in one test scene (study=, task=, method=, scene=, seed=)",
    "aggregate": "study-level tables over seeds (study=<name>)",
    "report": "results/REPORT.md: every study's tables, claims, figures, wall time",
    "batch": "run one stage on several cells in one process: batch <stage> --cell '<overrides>' ... [overrides]",
}


def _choices() -> str:
    """The tasks (lfd/tasks/ and the sculpting device), methods and studies a user can choose."""
    import textwrap

    from .config import CONF_DIR
    from .paths import method_names
    from .tasks import task_names

    rows = [
        ("Tasks (task=)", ("sculpt", *task_names())),
        ("Methods (method=)", method_names()),
        ("Studies (study=)", tuple(sorted(p.stem for p in (CONF_DIR / "study").glob("*.yaml")))),
    ]
    return "\n".join(
        textwrap.fill(", ".join(names), 100, initial_indent=f"{head}: ", subsequent_indent="  ") for head, names in rows
    )


USAGE = """usage: python -m lfd <stage> [key=value ...] [hydra options]

Stages:
{stages}

{choices}

Examples:
  python -m lfd synth task=sculpt seed=1
  python -m lfd table1 seed=0 --cfg job        # print the composed config
  python -m lfd synth -m seed=0,1,2             # Hydra multirun sweep
  python -m lfd <stage> --help                  # Hydra help: config groups and options
  python -m lfd batch execute study=rope_tighten task=rope seed=0 \\
      --cell "method=ours scene='length_m=1.3'" --cell "method=kinematic scene='length_m=1.3'"

The config tree is conf/ (see README.md); every run reads and writes files
under results/ and logs to MLflow (sqlite:///results/mlflow.db).
"""


class StageError(Exception):
    """A user-facing error: printed without a traceback, exit status 1."""


def _stage_fn(stage: str) -> Callable:
    if stage == "init-tracking":
        from .stages.tracking_init import init_tracking

        return init_tracking
    if stage == "synth":
        return _synth
    if stage == "align":
        from .stages.sculpt import align

        return align
    if stage == "table1":
        from .stages.sculpt import table1

        return table1
    if stage == "fit-policy":
        from .stages.sculpt_generalize import fit_policy_stage

        return fit_policy_stage
    if stage == "generalize":
        from .stages.sculpt_generalize import generalize

        return generalize
    if stage == "warp":
        from .stages.deformable import warp_stage

        return warp_stage
    if stage == "execute":
        from .stages.deformable import execute_stage

        return execute_stage
    if stage == "aggregate":
        return _aggregate
    if stage == "report":
        from .stages.report import report

        return report
    raise KeyError(stage)


def _synth(cfg, c):
    if c.task.name == "sculpt":
        from .stages.sculpt import synth_sculpt

        return synth_sculpt(cfg, c)
    from .stages.deformable import synth_deformable

    return synth_deformable(cfg, c)


def _aggregate(cfg, c):
    """The aggregate stage of the study's kind (:data:`lfd.config.STUDY_KINDS`)."""
    from .config import STUDY_KINDS

    kind = STUDY_KINDS[c.study.kind].aggregate
    if kind == "lfd.stages.sculpt:aggregate_table1":
        from .stages.sculpt import aggregate_table1

        return aggregate_table1(cfg, c)
    if kind == "lfd.stages.deformable_report:aggregate_deformable":
        from .stages.deformable_report import aggregate_deformable

        return aggregate_deformable(cfg, c)
    if kind == "lfd.stages.sculpt_aggregate:aggregate_generalize":
        from .stages.sculpt_aggregate import aggregate_generalize

        return aggregate_generalize(cfg, c)
    raise StageError(f"study={c.study.name} (kind {c.study.kind}) has no aggregate step")


def _discard_run_dir(cfg) -> None:
    """Remove the output directory Hydra made for a run that failed before its stage started,
    and the parents it made, up to and including ``results_dir``, where they are left empty."""
    from pathlib import Path

    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized() or HydraConfig.get().mode != RunMode.RUN:
        return
    out = Path(HydraConfig.get().runtime.output_dir).resolve()
    root = Path(str(cfg.get("results_dir", "results"))).resolve()
    if root not in out.parents:
        return
    for h in list(logging.root.handlers):  # Hydra's job log inside the run directory
        if isinstance(h, logging.FileHandler) and Path(h.baseFilename).resolve().parent == out:
            logging.root.removeHandler(h)
            h.close()
    import shutil

    shutil.rmtree(out, ignore_errors=True)
    p = out.parent
    while p == root or root in p.parents:
        try:
            p.rmdir()
        except OSError:
            break
        p = p.parent


def _run(stage: str, cfg, exit_on_error: bool = True, kept_cells: list | None = None) -> bool:
    """Validate ``cfg`` and run ``stage`` on it; a user-facing error is logged and printed, then
    exits with status 1 (``exit_on_error``) or returns False. A config that fails validation
    leaves no output directory behind.

    The stage holds the lock of its output (:func:`output_of`, :func:`lfd.jobcontrol.output_lock`)
    while it runs: a second process on the same output refuses with one line naming the first.
    Given ``kept_cells`` (a batch's list), the cell's files are kept when it has finished, and
    restored instead of computed when the same config, code and inputs made them (:mod:`lfd.kept`);
    its output is appended to the list."""
    from . import kept
    from .config import validate
    from .data import DemoValidationError
    from .jobcontrol import OutputBusy, output_lock
    from .sim.errors import SimulationDiverged

    started = False
    try:
        c = validate(cfg)
        target = output_of(stage, cfg, c)
        with output_lock(target, stage):
            started = True
            if kept_cells is not None and kept.restore(target, stage, cfg):
                log.info(
                    "%s: %s restored as the batch that finished it left it (same config, code and inputs)",
                    stage,
                    target,
                )
            else:
                _stage_fn(stage)(cfg, c)
                if kept_cells is not None:
                    kept.keep(target, stage, cfg)
            if kept_cells is not None:
                kept_cells.append(target)
    except (
        StageError,
        ValueError,
        DemoValidationError,
        SimulationDiverged,
        FileNotFoundError,
        KeyError,
        FloatingPointError,
        OutputBusy,
    ) as exc:
        if os.environ.get("LFD_DEBUG"):
            raise
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        log.error("%s failed: %s", stage, msg)
        print(f"lfd {stage}: error: {msg}", file=sys.stderr)
        if not started:
            _discard_run_dir(cfg)
        if exit_on_error:
            sys.exit(1)
        return False
    return True


def output_of(stage: str, cfg, c) -> "Path":
    """What ``stage`` writes for the config ``cfg`` (validated as ``c``): the directory or file
    whose lock (:func:`lfd.jobcontrol.output_lock`) the stage holds while it runs."""
    from pathlib import Path

    p = cfg.paths
    if stage == "init-tracking":
        return Path(p.tracking_init)
    if stage == "synth":
        if c.task.name == "sculpt":
            return Path(p.demos_dir)
        from .tasks import get_task

        # as lfd.stages.deformable.stage_demo_dir
        return Path(p.demos_dir) / (c.task.stage or get_task(c.task.name).stages[0])
    if stage == "align":
        return Path(p.aligned).parent
    if stage == "fit-policy":
        return Path(p.policy_dir)
    if stage in ("table1", "generalize"):
        return Path(p.cell_dir)
    if stage == "warp":  # one stage's warped demos, or every stage's
        return Path(p.warped_dir) / f"{c.task.stage}.npz" if c.task.stage else Path(p.warped_dir)
    if stage == "execute":
        return Path(p.scene_cell_dir)
    if stage == "aggregate":
        return Path(p.study_dir)
    if stage == "report":
        return Path(str(cfg.results_dir)) / "REPORT.md"
    raise KeyError(stage)


BATCH_USAGE = """usage: python -m lfd batch <stage> --cell '<overrides>' [--cell '<overrides>' ...] [overrides ...]

Runs <stage> once per --cell, in this one process: each cell's config is composed from
conf/ with the common overrides followed by the cell's own (space-separated, each written as
Hydra receives it after the shell, quotes kept: --cell "method=ours scene='length_m=1.3'"), as `python -m lfd <stage>
<overrides> <cell overrides>` composes it, and the
interpreter start, the imports and the MLflow set-up are paid once. The workflow batches the
cells of one study and seed this way. A failing cell is reported and the others still run;
the exit status is 1 if any cell failed. Snakemake deletes the outputs of a failed job, so each
finished cell is kept (.<name>.done/ beside its output) until the batch succeeds, and a rerun
restores the kept cells that the same config, code and inputs made instead of computing them.
Hydra flags (-m, --cfg) are not supported here: use the stage itself for those.
"""


def _batch(argv: list[str]) -> int:
    """``python -m lfd batch <stage> --cell '<overrides>' ... [common overrides]``."""
    import time

    t_start = time.perf_counter()
    parsed = _batch_args(argv)
    if isinstance(parsed, int):  # help printed (0) or a usage error (2)
        return parsed
    stage, cells, common = parsed

    logging.basicConfig(
        level=logging.INFO, format="[%(asctime)s][%(name)s][%(levelname)s] - %(message)s", stream=sys.stdout, force=True
    )
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from .config import CONF_DIR, register_configs

    register_configs()
    conf_dir = os.environ.get("LFD_CONF_DIR", str(CONF_DIR))
    failed, kept_cells = [], []
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=conf_dir, version_base="1.3", job_name=stage):
        # a stop signal ends the batch in the cell it interrupts; the finished cells are kept (lfd.kept)
        for k, cell in enumerate(cells, 1):
            if not _batch_cell(stage, k, len(cells), cell, common, conf_dir, kept_cells):
                failed.append(k)
    return _batch_summary(stage, len(cells), failed, kept_cells, t_start)


def _batch_args(argv: list[str]) -> tuple[str, list[list[str]], list[str]] | int:
    """``(stage, cells, common overrides)`` of a ``batch`` command line, each cell its own overrides;
    or the exit status when there is nothing to run: 0 after printing the usage (``-h``), 2 after a
    usage error (printed to stderr)."""
    import shlex

    if not argv or argv[0] in ("-h", "--help"):
        print(BATCH_USAGE)
        return 0
    stage, rest = argv[0], argv[1:]
    if stage not in STAGES or stage == "batch":
        print(
            f"lfd batch: error: unknown stage {stage!r}; choose one of: {', '.join(s for s in STAGES if s != 'batch')}",
            file=sys.stderr,
        )
        return 2
    cells, common = [], []
    i = 0
    while i < len(rest):
        a = rest[i]
        if a == "--cell" or a.startswith("--cell="):
            if a == "--cell":
                if i + 1 >= len(rest):
                    print('lfd batch: error: --cell needs a value, e.g. --cell "method=ours seed=1"', file=sys.stderr)
                    return 2
                val, i = rest[i + 1], i + 1
            else:
                val = a.split("=", 1)[1]
            cells.append(shlex.split(val, posix=False))  # keeps Hydra's quotes: scene='length_m=1.3'
        elif a.startswith("-"):
            print(
                f"lfd batch: error: option {a!r} is not supported in a batch (only --cell); "
                f"run `python -m lfd {stage} {a} ...` for one cell",
                file=sys.stderr,
            )
            return 2
        else:
            common.append(a)
        i += 1
    if not cells:
        print(
            "lfd batch: error: no --cell given; e.g. lfd batch execute study=rope_tighten task=rope seed=0 "
            "--cell \"method=ours scene='length_m=1.3'\"",
            file=sys.stderr,
        )
        return 2
    return stage, cells, common


def _batch_cell(
    stage: str, k: int, n: int, cell: list[str], common: list[str], conf_dir: str, kept_cells: list
) -> bool:
    """Run ``stage`` on cell ``k`` of ``n`` (overrides ``common`` then ``cell``) inside the batch's Hydra
    context; True if it succeeded. A stage that fails gives False (:func:`_run` reports it), and so does
    an exception (a bad override or a bug), reported in the log and on stderr, so that the batch goes on
    with the other cells; with ``LFD_DEBUG`` set the exception propagates."""
    import time

    from hydra import compose

    from .cli_errors import translate

    ov = [*common, *cell]
    log.info("batch %s: cell %d/%d: %s", stage, k, n, " ".join(ov))
    t0 = time.perf_counter()
    try:
        cfg = compose(config_name="config", overrides=ov)
        ok = _run(stage, cfg, exit_on_error=False, kept_cells=kept_cells)
    except Exception as exc:  # a bad override or a bug: report it, run the other cells
        if os.environ.get("LFD_DEBUG"):
            raise
        msg = translate(exc, ov, conf_dir, stage, compose=lambda o: compose(config_name="config", overrides=o))
        if msg is None:
            log.exception("batch %s: cell %d/%d failed", stage, k, n)
        else:
            log.error("batch %s: cell %d/%d: %s", stage, k, n, msg)
        print(f"lfd batch {stage}: error in cell {k} ({' '.join(cell)}): {msg or exc}", file=sys.stderr)
        ok = False
    log.info("batch %s: cell %d/%d %s in %.1f s", stage, k, n, "done" if ok else "FAILED", time.perf_counter() - t0)
    return ok


def _batch_summary(stage: str, n: int, failed: list[int], kept_cells: list, t_start: float) -> int:
    """Log the batch's totals, report the ``failed`` cells (of ``n``) and give the exit status: 1 if
    any failed; else 0, the kept cells' outputs no longer marked for removal (:mod:`lfd.kept`)."""
    import resource
    import time

    ru = resource.getrusage(resource.RUSAGE_SELF)
    # read by workflow/scripts/profile_reproduction.py (the process's own CPU, start-up included)
    log.info(
        "batch %s: %d cells, %d done, %.1f s wall, %.1f s CPU",
        stage,
        n,
        n - len(failed),
        time.perf_counter() - t_start,
        ru.ru_utime + ru.ru_stime,
    )
    if failed:
        print(
            f"lfd batch {stage}: {len(failed)} of {n} cells failed: {failed} (see the log above); "
            "the others completed and are kept: a rerun computes only the failed ones",
            file=sys.stderr,
        )
        return 1
    from . import kept

    for target in kept_cells:  # Snakemake keeps the outputs of a job that succeeded
        kept.discard(target)
    return 0


_VALUE_FLAGS = {
    "--cfg",
    "-c",
    "--package",
    "-p",
    "--config-path",
    "-cp",
    "--config-name",
    "-cn",
    "--config-dir",
    "-cd",
    "--experimental-rerun",
    "--shell-completion",
}


def _order_args(args: list[str]) -> list[str]:
    """Hydra flags first, then the overrides (argparse cannot interleave them)."""
    flags, overrides = [], []
    i = 0
    while i < len(args):
        a = args[i]
        if a.startswith("-"):
            flags.append(a)
            if a in _VALUE_FLAGS and i + 1 < len(args):
                flags.append(args[i + 1])
                i += 1
            elif (
                a in ("--info", "-i")
                and i + 1 < len(args)
                and "=" not in args[i + 1]
                and not args[i + 1].startswith("-")
            ):
                flags.append(args[i + 1])
                i += 1
        else:
            overrides.append(a)
        i += 1
    return flags + overrides


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m lfd`` and the ``lfd`` script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(USAGE.format(stages="\n".join(f"  {k:<14} {v}" for k, v in STAGES.items()), choices=_choices()))
        return 0
    from .jobcontrol import install_stop_handlers, restore_handlers

    stage = argv[0]
    try:  # SIGINT/SIGTERM/SIGHUP unwind the stage (lfd.jobcontrol); the caller's handlers come back after
        previous = install_stop_handlers()
    except ValueError:  # not the main thread: signals are not ours to handle
        previous = None
    try:
        return _batch(argv[1:]) if stage == "batch" else _main_stage(stage, argv)
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        kept = "; the finished cells are kept" if stage == "batch" else ""
        print(
            f"lfd {stage}: stopped by {signal.Signals(signum).name}: no half-written file is left, an open "
            f"MLflow run ended KILLED{kept}",
            file=sys.stderr,
        )
        return 128 + signum
    finally:
        if previous is not None:
            restore_handlers(previous)


def _main_stage(stage: str, argv: list[str]) -> int:
    if stage not in STAGES:
        print(f"lfd: error: unknown stage {stage!r}; choose one of: {', '.join(STAGES)}", file=sys.stderr)
        return 2
    from .config import CONF_DIR

    conf_dir = os.environ.get("LFD_CONF_DIR", str(CONF_DIR))
    args = argv[1:]
    if any(a in ("--help", "-h") for a in args):
        print(_stage_help(stage, conf_dir))
        return 0
    import hydra

    from .config import register_configs

    register_configs()

    @hydra.main(config_path=conf_dir, config_name="config", version_base="1.3")
    def _app(cfg):
        _run(stage, cfg)

    ordered = _order_args(args)
    overrides = [a for a in ordered if not a.startswith("-") and a not in _flag_values(ordered)]
    sys.argv = [f"lfd {stage}", *ordered, f"hydra.job.name={stage}"]
    # Hydra re-raises a config error instead of printing its own message: lfd's is printed below
    user_full = "HYDRA_FULL_ERROR" in os.environ or os.environ.get("LFD_DEBUG")
    os.environ.setdefault("HYDRA_FULL_ERROR", "1")
    try:
        _app()
    except Exception as exc:
        if user_full:
            raise
        msg = _config_message(exc, overrides, conf_dir, stage)
        if msg is None:
            raise
        print(f"lfd {stage}: error: {msg}", file=sys.stderr)
        return 1
    finally:
        if not user_full:
            os.environ.pop("HYDRA_FULL_ERROR", None)
    return 0


def _flag_values(ordered: list[str]) -> set[str]:
    """The values of Hydra's value flags (``--cfg job``: ``job``), which are not overrides."""
    return {ordered[i + 1] for i, a in enumerate(ordered[:-1]) if a in _VALUE_FLAGS or a in ("--info", "-i")}


def _config_message(exc: Exception, overrides: list[str], conf_dir: str, stage: str) -> str | None:
    """lfd's message for a Hydra config error raised by ``hydra.main`` (None: not one)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from .cli_errors import translate

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=conf_dir, version_base="1.3"):
        return translate(exc, overrides, conf_dir, stage, compose=lambda o: compose(config_name="config", overrides=o))


def _stage_help(stage: str, conf_dir: str) -> str:
    """``python -m lfd <stage> --help``: the stage, its config groups and their options."""
    from .cli_errors import groups_help

    return (
        f"usage: python -m lfd {stage} [key=value ...] [-m] [--cfg job]\n\n"
        f"{stage}: {STAGES[stage]}\n\n"
        "Config groups (choose one option each, e.g. task=rope method=ours):\n"
        f"{groups_help(conf_dir)}\n\n"
        "Any value of the composed config can be set as key=value (e.g. seed=1,\n"
        "task.params.length_m=1.6); a sweep is -m key=a,b.\n"
        f"  python -m lfd {stage} --cfg job     print the composed config (every key and its value)\n"
        f"  python -m lfd {stage} --hydra-help  Hydra's own options\n"
    )
