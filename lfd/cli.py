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
import sys
from typing import Callable

log = logging.getLogger("lfd")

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
}

USAGE = """usage: python -m lfd <stage> [key=value ...] [hydra options]

Stages:
{stages}

Examples:
  python -m lfd synth task=sculpt seed=1
  python -m lfd table1 seed=0 --cfg job        # print the composed config
  python -m lfd synth -m seed=0,1,2             # Hydra multirun sweep
  python -m lfd <stage> --help                  # Hydra help: config groups and options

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
    if c.study.name == "sculpt_table1":
        from .stages.sculpt import aggregate_table1

        return aggregate_table1(cfg, c)
    if c.study.task:
        from .stages.deformable_report import aggregate_deformable

        return aggregate_deformable(cfg, c)
    if c.study.variants:
        from .stages.sculpt_aggregate import aggregate_generalize

        return aggregate_generalize(cfg, c)
    raise StageError(f"study={c.study.name} has no aggregate step")


def _run(stage: str, cfg) -> None:
    from .config import validate
    from .data import DemoValidationError
    from .sim.errors import SimulationDiverged

    try:
        c = validate(cfg)
        _stage_fn(stage)(cfg, c)
    except (StageError, ValueError, DemoValidationError, SimulationDiverged, FileNotFoundError, KeyError, FloatingPointError) as exc:
        if os.environ.get("LFD_DEBUG"):
            raise
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        log.error("%s failed: %s", stage, msg)
        print(f"lfd {stage}: error: {msg}", file=sys.stderr)
        sys.exit(1)


_VALUE_FLAGS = {"--cfg", "-c", "--package", "-p", "--config-path", "-cp", "--config-name", "-cn",
                "--config-dir", "-cd", "--experimental-rerun", "--shell-completion"}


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
            elif a in ("--info", "-i") and i + 1 < len(args) and "=" not in args[i + 1] and not args[i + 1].startswith("-"):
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
        print(USAGE.format(stages="\n".join(f"  {k:<14} {v}" for k, v in STAGES.items())))
        return 0
    stage = argv[0]
    if stage not in STAGES:
        print(f"lfd: error: unknown stage {stage!r}; choose one of: {', '.join(STAGES)}", file=sys.stderr)
        return 2
    import hydra

    from .config import CONF_DIR, register_configs

    register_configs()
    conf_dir = os.environ.get("LFD_CONF_DIR", str(CONF_DIR))

    @hydra.main(config_path=conf_dir, config_name="config", version_base="1.3")
    def _app(cfg):
        _run(stage, cfg)

    sys.argv = [f"lfd {stage}", *_order_args(argv[1:]), f"hydra.job.name={stage}"]
    _app()
    return 0
