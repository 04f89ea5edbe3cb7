"""The ``aggregate`` stage of the deformable-object studies (paper 001): tables, claims, figures.

Reads the study's config, calls :func:`lfd.experiments.deformable_report.study_report` and
writes what it returns (``all_cells.csv``, ``summary.csv``, ``claims.csv``, the figures and
the study's page), then logs them to the study's MLflow parent run.

Kept apart from :mod:`lfd.stages.deformable` (synth, warp, execute) so that editing how a
study is summarised does not rerun its simulations (Snakemake tracks each job's code files).
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from .. import tracking
from ..config import CONF_DIR, LfdConfig
from ..data import atomic_path, atomic_write_text
from ..experiments import deformable_report as report

# the report's helpers, importable from here as before
from ..paths import cell_dir, path_for, scene_label

log = logging.getLogger(__name__)

__all__ = ["aggregate_deformable", "load_claims", "load_claimset"]


def _write(path, text):
    atomic_write_text(path, text)


def _claims_file(study: str) -> Path:
    return CONF_DIR / "claims" / f"{study}.yaml"


def load_claimset(study: str):
    """Claims of the paper checked by a study and their tolerance (``conf/claims/<study>.yaml``, read by
    aggregate only; :func:`lfd.claims.load_deformable_claims`). No file: no claims."""
    from ..claims import DeformableClaims, SimilarTolerance, load_deformable_claims

    f = _claims_file(study)
    if not f.exists():
        return DeformableClaims(claims=(), similar=SimilarTolerance())
    return load_deformable_claims(f)


def load_claims(study: str) -> list[dict]:
    """Claims of the paper checked by a study (``conf/claims/<study>.yaml``; read by aggregate only)."""
    return list(load_claimset(study).claims)


def _method_params(method: str) -> dict:
    """The default ``params`` of ``conf/method/<method>.yaml`` (as written, unresolved)."""
    mfile = CONF_DIR / "method" / f"{method}.yaml"
    return OmegaConf.load(mfile).get("params", {}) if mfile.exists() else {}


def _variant_label(v: str, short: bool = False, swept: tuple = ()) -> str:
    """:func:`lfd.experiments.deformable_report._variant_label` with the methods' defaults of ``conf/``."""
    return report._variant_label(v, short=short, swept=swept, method_params=_method_params)


def study_files(cfg: DictConfig) -> report.StudyFiles:
    """Where a study's cells, warped demos and demos lie: the config's path templates (:mod:`lfd.paths`)."""
    return report.StudyFiles(
        study_dir=Path(cfg.paths.study_dir),
        cell=lambda scene, variant, seed: cell_dir(cfg, variant=variant, seed=seed, scene=scene),
        warped=lambda scene, seed: path_for(cfg, "warped_dir", scene=scene_label(scene), seed=seed),
        demos=lambda seed: path_for(cfg, "demos_dir", seed=seed),
        method_params=_method_params,
    )


def aggregate_deformable(cfg: DictConfig, c: LfdConfig) -> Path:
    """Study table (mean ± sd over seeds), paper numbers, claims, figures."""
    from lfd.plots.sculpt import save_figure

    from ..plots.deformable import placeholder

    study_dir = Path(cfg.paths.study_dir)
    cs = load_claimset(c.study.name)
    rep = report.study_report(
        c.study, study_files(cfg), partial=c.aggregate_partial, claims=list(cs.claims), similar=cs.similar
    )
    summary, metrics = rep.summary, rep.metrics
    _write(
        study_dir / "all_cells.csv",
        rep.all_cells.drop(columns=["message"], errors="ignore").to_csv(index=False, float_format="%.8g"),
    )
    _write(study_dir / "summary.csv", summary.to_csv(index=False, float_format="%.6g"))
    name = c.study.table or "table"
    files = [study_dir / "summary.csv"]
    if rep.claims is not None:
        _write(study_dir / "claims.csv", rep.claims.to_csv(index=False))
        files.append(study_dir / "claims.csv")
    for fname, fig in rep.figures.items():
        files.append(save_figure(fig, study_dir / fname))
    # headline figure for the Snakemake report
    main = study_dir / ("sweep.png" if (study_dir / "sweep.png").exists() else "gains.png")
    if not main.exists():
        main = study_dir / "warped_demos.png"
    if main.exists():
        with atomic_path(study_dir / "figure.png") as tmp:
            shutil.copyfile(main, tmp)
    else:
        save_figure(placeholder("no figure: no warped demos or plans found"), study_dir / "figure.png")
    _write(study_dir / f"{name}.md", rep.markdown)
    files.append(study_dir / f"{name}.md")
    if c.tracking.enabled:
        with tracking.study_parent_run(c.tracking, cfg.paths.tracking_init, c.study.name) as ml:
            mets = {}
            for r in summary.itertuples(index=False):
                rd = dict(zip(summary.columns, r))
                for stage, key, *_ in metrics:
                    v = rd[f"{stage}.{key}.mean"]
                    if np.isfinite(v):
                        mets[tracking.metric_key(f"{stage}.{key}", rd["scene"], rd["variant"])] = float(v)
            ml.log_metrics(mets)
            for f in files:
                ml.log_artifact(str(f), artifact_path="files")
    log.info("wrote %s", study_dir / f"{name}.md")
    return study_dir / f"{name}.md"
