"""Provenance: a stage refuses an input that another configuration made.

Every product of a stage records what made it: the sculpting demos and aligned
demos a hash of the config parts they depend on (:func:`lfd.config.config_hash`
of ``task``, ``sim``, ``seed`` and, aligned, ``align``), a deformable demo its
task, stage, seed and the task's parameters. The stage that reads it compares
that record with what its own composed config implies, so a file made under
another budget, or by hand with other overrides, is never taken for this run's
(the budgets also write to separate roots, ``conf/budget/*.yaml``).

Plain Python: no Hydra, Snakemake or MLflow here.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["StaleInputError", "differences", "check_made_by"]


class StaleInputError(ValueError):
    """An input file was made by another configuration than the run reading it."""


def _plain(v: Any) -> Any:
    """JSON-normal form: tuples as lists, numpy scalars as Python numbers, keys as strings."""
    return json.loads(json.dumps(v, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def differences(recorded: Mapping, expected: Mapping, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """Keys whose values differ between two nested mappings, ``[(dotted key, recorded, expected)]``.

    A key missing on one side is reported with ``None`` on that side. Values
    are compared in their JSON form (a tuple equals the list it is saved as).
    """
    rec, exp = _plain(dict(recorded)), _plain(dict(expected))
    out: list[tuple[str, Any, Any]] = []
    for k in sorted(set(rec) | set(exp)):
        a, b = rec.get(k), exp.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += differences(a, b, f"{prefix}{k}.")
        elif not _equal(a, b):
            out.append((f"{prefix}{k}", a, b))
    return out


def check_made_by(path: str | Path, recorded: Mapping, expected: Mapping, remake: str) -> None:
    """Raise :class:`StaleInputError` unless ``recorded`` (from ``path``) agrees with ``expected``.

    Parameters
    ----------
    path : str or Path
        The input file (named in the message).
    recorded : mapping
        What the file says made it (a subset of its metadata).
    expected : mapping
        The same keys as this run's config implies them.
    remake : str
        The command that makes the file for this run's config, for the message.
    """
    diff = differences(recorded, expected)
    if not diff:
        return
    shown = "; ".join(f"{k} is {a!r} in the file, {b!r} in this run" for k, a, b in diff[:3])
    more = f" (and {len(diff) - 3} more)" if len(diff) > 3 else ""
    raise StaleInputError(
        f"{path} was made by another configuration than this run's: {shown}{more}. It was not used. "
        f"A file made under another budget or by hand with other overrides is never taken as up to date: "
        f"delete it (or its directory) and remake it with `{remake}` (Snakemake remakes a deleted file itself)"
    )
