"""The finished cells of a batch survive its failure, and a rerun computes only the rest.

Snakemake removes every output of a job that fails or is stopped (and a job's outputs before it
runs again), so the cells a ``python -m lfd batch`` job finished would be lost with the one that
failed. So each cell the batch finishes is kept: hard links of its files in
``<parent>/.<name>.done/`` beside its output directory (:func:`lfd.cli.output_of`), which Snakemake does not
know of, and ``identity.json`` there, written last:

- the cell's config (:func:`lfd.config.config_hash`) and stage;
- the code: the sha256 of each ``lfd`` source file loaded in the process when the cell ended;
- the inputs: size and mtime of each file under the cell's input paths (``paths.demos_dir``,
  ``aligned``, ``policy_dir``, ``warped_dir``, less its own output).

When the batch runs the cell again it restores the kept files instead of computing them if all
three are unchanged, and computes the cell otherwise. A batch that succeeds removes its keeps.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import sys
from pathlib import Path

log = logging.getLogger(__name__)

__all__ = ["keep", "restore", "discard"]

#: the ``paths.*`` entries a batched stage reads (warp: demos; execute: warped demos; fit-policy:
#: aligned demos; generalize: policies, demos and aligned demos)
INPUT_PATHS = ("demos_dir", "aligned", "policy_dir", "warped_dir")


def _keep_dir(target: Path) -> Path:
    return target.parent / f".{target.name}.done"


def _files(root: Path) -> list[Path]:
    """``root`` if it is a file, else the files under it (hidden ones left out), sorted."""
    if root.is_file():
        return [root]
    return sorted(
        p for p in root.rglob("*") if p.is_file() and not any(s.startswith(".") for s in p.relative_to(root).parts)
    )


def _outputs(target: Path) -> dict[str, Path]:
    """The files the cell wrote, by their name in the keep: ``target`` itself, or those under it."""
    return {f.name if f == target else str(f.relative_to(target)): f for f in _files(target)}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _identity(stage: str, cfg, target: Path) -> dict:
    """Stage, config hash and input files of the cell (the code is added by :func:`keep`)."""
    from omegaconf import OmegaConf

    from .config import config_hash

    inputs = {}
    for key in INPUT_PATHS:
        try:
            p = OmegaConf.select(cfg, f"paths.{key}")
        except Exception:  # noqa: BLE001 - an interpolation this task does not define (scene for sculpt)
            continue
        p = Path(str(p)) if p is not None else None
        if p is None or p == target or target in p.parents or p in target.parents:
            continue  # not an input of this cell, its own output, or what holds it
        for f in _files(p):
            st = f.stat()
            inputs[str(f)] = [st.st_size, st.st_mtime_ns]
    return {"stage": stage, "config": config_hash(cfg), "inputs": inputs}


def _code() -> dict:
    """sha256 of the source file of each ``lfd`` module loaded in this process."""
    files = {
        getattr(m, "__file__", None)
        for name, m in list(sys.modules.items())
        if name == "lfd" or name.startswith("lfd.")
    }
    return {f: _sha256(Path(f)) for f in sorted(f for f in files if f and os.path.isfile(f))}


def _link(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.unlink(missing_ok=True)
    try:
        os.link(src, dst)
    except OSError:  # a file system without hard links
        shutil.copy2(src, dst)


def keep(target: str | os.PathLike, stage: str, cfg) -> None:
    """Keep the files of the finished cell whose output is ``target`` (a file or a directory)."""
    from .data import atomic_write_text

    target = Path(target)
    d = _keep_dir(target)
    discard(target)
    outputs = _outputs(target)
    for name, f in outputs.items():
        _link(f, d / "files" / name)
    rec = {**_identity(stage, cfg, target), "code": _code(), "files": sorted(outputs), "is_dir": target.is_dir()}
    atomic_write_text(d / "identity.json", json.dumps(rec))


def restore(target: str | os.PathLike, stage: str, cfg) -> bool:
    """Put back the kept files of the cell whose output is ``target`` if its config, code and
    inputs are those it was kept with (True); otherwise discard them (False)."""
    target = Path(target)
    d = _keep_dir(target)
    try:
        rec = json.loads((d / "identity.json").read_text())
    except (OSError, ValueError):
        discard(target)
        return False
    same = (
        {k: rec.get(k) for k in ("stage", "config", "inputs")} == _identity(stage, cfg, target)
        and all(os.path.isfile(f) and _sha256(Path(f)) == h for f, h in rec["code"].items())
        and all((d / "files" / n).is_file() for n in rec["files"])
    )
    if not same:
        log.info("kept files of %s are not this config's, code's or inputs': computing it", target)
        discard(target)
        return False
    for n in rec["files"]:
        _link(d / "files" / n, target / n if rec["is_dir"] else target)
    return True


def discard(target: str | os.PathLike) -> None:
    """Remove the kept files of the cell whose output is ``target``, if any."""
    shutil.rmtree(_keep_dir(Path(target)), ignore_errors=True)
