"""Hydra's config-group choices of one more composition, without composing it.

The workflow names the YAML inputs of a job by the group options its composed config chose
(``cfg.hydra.runtime.choices``: ``method: gwdl``, ``sim/medium: clay``, ...). A job of one method
variant, study and medium differs from a config composed already (the workflow's base config)
by a few overrides, and composing each of them with Hydra costs 0.2 s (a DAG needs a hundred).

:func:`derived_choices` gives the same choices from the base config's: an override
``group=option`` sets that group's choice, a value override (``method.params.order=3``) sets
none, and the defaults entries of the primary config that interpolate choices
(``optional budget_task: ${task}_${budget}``) are re-resolved. This is Hydra's rule as long as
neither the chosen option nor the option it replaces has a defaults list that selects a group
option itself (``sim/sculpt.yaml``'s ``- medium: clay``); in that case, and for any override
form other than a plain ``key=value``, it returns None and the caller composes.
tests/test_dag_build.py compares its result with Hydra's for the workflow's compositions.
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

import yaml

__all__ = ["derived_choices"]

_OVERRIDE = re.compile(r"^(?P<key>[A-Za-z_][\w./-]*)=(?P<value>.*)$")
_NAME = re.compile(r"^[\w.-]+$")
_INTERP = re.compile(r"\$\{([^{}]+)\}")


@lru_cache(maxsize=None)
def _defaults(path: Path) -> tuple | None:
    """The defaults list of a YAML config file (None: the file does not exist)."""
    if not path.is_file():
        return None
    data = yaml.safe_load(path.read_text()) or {}
    return tuple(data.get("defaults", ()) if isinstance(data, dict) else ())


def _selects_no_group(path: Path) -> bool:
    """Whether a group option's defaults list only names configs (``- method_schema``, ``_self_``)."""
    d = _defaults(path)
    return d is not None and all(isinstance(e, str) for e in d)


@lru_cache(maxsize=None)
def _primary_keys(conf_dir: Path, config_name: str) -> frozenset:
    data = yaml.safe_load((conf_dir / f"{config_name}.yaml").read_text()) or {}
    return frozenset(k for k in data if k != "defaults")


def _split(override: str) -> tuple[str, str] | None:
    m = _OVERRIDE.match(override)
    return (m["key"], m["value"]) if m else None


def derived_choices(
    conf_dir: str | Path, base_choices: dict, base_overrides: list[str], extra: list[str], config_name: str = "config"
) -> dict | None:
    """Choices of composing ``base_overrides + extra``, from those of ``base_overrides``.

    Parameters
    ----------
    conf_dir : path
        The config tree (``conf/``).
    base_choices : mapping
        ``hydra.runtime.choices`` of the composition of ``base_overrides``.
    base_overrides, extra : list of str
        Hydra overrides.
    config_name : str
        The primary config.

    Returns
    -------
    dict or None
        The choices, or None where they cannot be derived this way (compose instead).
    """
    conf_dir = Path(conf_dir)
    base_groups = set()
    for o in base_overrides:
        kv = _split(o)
        if kv is None:
            return None
        if (conf_dir / kv[0]).is_dir():
            base_groups.add(kv[0])
    choices = dict(base_choices)
    for o in extra:
        kv = _split(o)
        if kv is None:
            return None  # +key, ~key, key@package=..., ...: leave those to Hydra
        key, value = kv
        if (conf_dir / key).is_dir():
            if key in base_groups or not _NAME.match(value):
                return None
            new, old = conf_dir / key / f"{value}.yaml", choices.get(key)
            if not _selects_no_group(new) or old is None or not _selects_no_group(conf_dir / key / f"{old}.yaml"):
                return None
            choices[key] = value
        elif "." not in key and key not in _primary_keys(conf_dir, config_name):
            return None  # neither a group of conf/ nor a value of the primary config
    chosen = base_groups | {kv[0] for kv in map(_split, extra) if (conf_dir / kv[0]).is_dir()}
    primary = _defaults(conf_dir / f"{config_name}.yaml") or ()
    for entry in primary:
        if not isinstance(entry, dict):
            continue
        for k, v in entry.items():
            group = str(k).split()[-1]
            if isinstance(v, str) and "${" in v and group not in chosen:
                refs = _INTERP.findall(v)
                if any(r not in choices or choices[r] is None for r in refs):
                    return None
                choices[group] = _INTERP.sub(lambda m: str(choices[m.group(1)]), v)
    return choices
