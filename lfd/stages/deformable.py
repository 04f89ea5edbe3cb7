"""``synth`` for the PyBullet tasks (rope, pipe, towel, whiteboard): 5 demos + clouds + a figure."""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from ..config import LfdConfig

log = logging.getLogger(__name__)


def synth_deformable(cfg: DictConfig, c: LfdConfig) -> list[Path]:
    from ..sim.deformable import plot_demos, synthesize

    params = OmegaConf.to_container(cfg.task.params, resolve=True)
    out_dir = Path(cfg.paths.demos_dir)
    if c.task.stage is not None:
        out_dir = out_dir / c.task.stage
    log.info("synthesising %d %s demonstrations (seed %d, stage %s) into %s", c.task.n_demos, c.task.name, c.seed, c.task.stage or "first", out_dir)
    paths = synthesize(c.task.name, params, c.seed, c.task.n_demos, out_dir, stage=c.task.stage)
    fig = plot_demos(paths, out_dir / "demos.png")
    log.info("wrote %d demos and %s", len(paths), fig)
    return paths
