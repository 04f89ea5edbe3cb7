"""The upstream ``init-tracking`` stage: MLflow store, experiments, parent runs."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from .. import tracking
from ..config import CONF_DIR, LfdConfig
from ..data import atomic_write_text

log = logging.getLogger(__name__)


def study_experiments(conf_dir: Path = CONF_DIR) -> dict[str, str]:
    """study name -> MLflow experiment name, for every file in ``conf/study``."""
    out = {}
    for f in sorted((conf_dir / "study").glob("*.yaml")):
        node = OmegaConf.load(f)
        name = node.get("name", f.stem)
        out[name] = node.get("experiment", name)
    return out


def init_tracking(cfg: DictConfig, c: LfdConfig) -> Path:
    """Create the MLflow store and one experiment + parent run per study."""
    out = Path(cfg.paths.tracking_init)
    exps = study_experiments()
    if c.tracking.enabled:
        info = tracking.init_store(c.tracking.tracking_uri, c.tracking.artifact_dir, exps)
        log.info("MLflow store %s ready with %d experiments", tracking.resolve_uri(c.tracking.tracking_uri), len(info))
    else:
        info = {s: {"experiment": e, "experiment_id": "", "parent_run_id": ""} for s, e in exps.items()}
    atomic_write_text(out, json.dumps(info, indent=2, sort_keys=True))
    return out
