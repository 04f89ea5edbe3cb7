"""lfd's own one-line messages for config mistakes on the command line.

Hydra reports a mistyped override in its own terms (an ANTLR parse error, "To append to your
config use +key=value", the internal ``*_schema`` options among a group's choices). This module
turns each such error into one line that names what to type instead:

=================================  ==============================================================
mistake                             message
=================================  ==============================================================
unknown option of a group           the group's user-facing options and the nearest one
unknown key                         the keys valid at that level and the nearest one
an existing key added with ``+``    the override without the ``+``
a missing ``=``                     ``key=value``
a value with ``=`` or spaces        the value quoted
``a,b`` without ``-m``              ``-m`` for a sweep, or the value quoted
a value of the wrong type           the key's expected type, as OmegaConf states it
=================================  ==============================================================

Used by :mod:`lfd.cli` (``python -m lfd <stage>`` and ``python -m lfd batch``) and by
:func:`compose_config`. Only Hydra and OmegaConf are needed; no stage is imported.
"""

from __future__ import annotations

import difflib
import re
from pathlib import Path

__all__ = ["ConfigError", "INTERNAL_GROUPS", "user_groups", "translate", "compose_config", "groups_help"]

#: Config groups that are the workflow's plumbing, not a user's choice: the per-budget sizes of a
#: task, study or method (selected from ``budget``) and Hydra's own launcher configs.
INTERNAL_GROUPS = ("budget_task", "budget_study", "budget_method", "hydra")


class ConfigError(ValueError):
    """A config mistake on the command line, with lfd's one-line message."""


def user_groups(conf_dir) -> dict[str, list[str]]:
    """The config groups a user chooses from and their options, ``{"method": ["gmr", ...], "sim/medium": [...]}``.

    Groups are the directories of ``conf_dir`` (nested ones as ``sim/medium``) that hold a YAML
    file, less :data:`INTERNAL_GROUPS`; options are the YAML files' stems, less the structured
    schemas (``*_schema``, registered in code, never chosen).
    """
    root = Path(conf_dir)
    out = {}
    for d in sorted(p for p in root.rglob("*") if p.is_dir()):
        group = d.relative_to(root).as_posix()
        if group.split("/")[0] in INTERNAL_GROUPS:
            continue
        opts = sorted(f.stem for f in d.glob("*.yaml") if not f.stem.endswith("_schema"))
        if opts:
            out[group] = opts
    return out


def groups_help(conf_dir) -> str:
    """The config groups and their options, one line per group (``--help``)."""
    groups = user_groups(conf_dir)
    width = max(len(g) for g in groups)
    return "\n".join(f"  {g:<{width}}  {', '.join(o)}" for g, o in groups.items())


def _nearest(word: str, choices) -> str:
    m = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.5)
    return f"; did you mean {m[0]}?" if m else ""


def _split(override: str) -> tuple[str, str | None]:
    """``"+a.b=c"`` -> ``("a.b", "c")``; no ``=`` -> ``(override, None)``."""
    if "=" not in override:
        return override.lstrip("+~"), None
    k, v = override.split("=", 1)
    return k.lstrip("+~"), v


def _parse_error(overrides: list[str], stage: str) -> str:
    """The message for the first override Hydra's grammar rejects."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser = OverridesParser.create()
    for i, o in enumerate(overrides):
        try:
            parser.parse_override(o)
            continue
        except HydraException:
            pass
        key, val = _split(o)
        if val is None:
            nxt = overrides[i + 1] if i + 1 < len(overrides) else None
            value = nxt if nxt is not None and "=" not in nxt else "<value>"
            return f"'{o}' is not an override (no '='): write {key}={value}, with no spaces around '='"
        if "=" in val or " " in val:
            return (
                f"the value of '{o}' contains '=' or a space: quote it for Hydra, and the whole for the "
                f"shell: \"{key}='{val}'\""
            )
        return (
            f"cannot read the override '{o}': write key=value; quote a value with spaces, '=', ',', "
            f"brackets or quotes ({key}='...'), a list is {key}=[a,b], a sweep is "
            f"python -m lfd {stage} -m {key}=a,b"
        )
    return "cannot read the overrides: write each as key=value"


def _valid_keys(cfg, key: str) -> tuple[str, list[str]]:
    """The deepest existing parent of ``key`` in ``cfg`` and the keys it holds."""
    from omegaconf import DictConfig, OmegaConf

    parts = key.split(".")
    for n in range(len(parts) - 1, -1, -1):
        parent = ".".join(parts[:n])
        node = OmegaConf.select(cfg, parent, default=None) if parent else cfg
        if isinstance(node, DictConfig):
            return parent, [str(k) for k in node.keys() if not (not parent and str(k) == "hydra")]
    return "", []


def translate(exc: Exception, overrides: list[str], conf_dir, stage: str = "<stage>", compose=None) -> str | None:
    """lfd's one-line message for a Hydra config error, or None if ``exc`` is not one.

    Parameters
    ----------
    exc : Exception
        What Hydra raised while composing the config.
    overrides : list of str
        The overrides as typed (after the shell).
    conf_dir : path-like
        The config tree (``conf/``), for the groups' options.
    stage : str
        The stage, for the commands the message suggests.
    compose : callable, optional
        ``compose(overrides) -> DictConfig``; used to list the valid keys of an unknown key's
        level (composed without that override).
    """
    from hydra.errors import ConfigCompositionException, MissingConfigException, OverrideParseException

    text = str(exc)
    grammar = re.match(
        r"(missing \S+ at|mismatched input|extraneous input|no viable alternative|token recognition)", text
    )  # ANTLR's messages, as Hydra's argument parser re-raises them
    if isinstance(exc, OverrideParseException) or isinstance(exc.__cause__, OverrideParseException) or grammar:
        return _parse_error(overrides, stage)
    if isinstance(exc, MissingConfigException):
        m = re.search(r"Could not find '([^']+)'", text)
        if not m:
            return None
        group, _, opt = m.group(1).rpartition("/")
        if not group:
            return None
        opts = user_groups(conf_dir).get(group) or sorted(o for o in (exc.options or []) if not o.endswith("_schema"))
        return f"unknown {group} '{opt}': choose one of {', '.join(opts)}{_nearest(opt, opts)}"
    if not isinstance(exc, ConfigCompositionException):
        return None
    m = re.search(r"Ambiguous value for argument '([^']+)'", text)
    if m:
        key, val = _split(m.group(1))
        return (
            f"'{m.group(1)}' lists several values: to sweep over them add -m "
            f"(python -m lfd {stage} -m {m.group(1)}); for one string value quote it: \"{key}='{val}'\""
        )
    m = re.search(r"Could not append to config\. An item is already at '([^']+)'", text)
    if m:
        bad = next((o for o in overrides if o.startswith("+") and _split(o)[0] == m.group(1)), f"+{m.group(1)}=...")
        return f"'{bad}' adds a key that already exists: write {bad.lstrip('+')}"
    m = re.search(r"Could not override '([^']+)'", text)
    if m:
        key = m.group(1)
        groups = user_groups(conf_dir)
        if key in groups or key.replace(".", "/") in groups:
            return None  # a group: Hydra says more precisely what went wrong
        nested = [g for g in groups if g.rsplit("/", 1)[-1] == key]
        if nested:
            val = _split(next((o for o in overrides if _split(o)[0] == key), key + "="))[1]
            return f"'{key}' is the config group {nested[0]}: write {nested[0]}={val}"
        level, keys = "", []
        if compose is not None:
            rest = [o for o in overrides if _split(o)[0] != key]
            try:
                level, keys = _valid_keys(compose(rest), key)
            except Exception:  # noqa: BLE001 - the other overrides fail too: list nothing rather than guess
                level, keys = "", []
        leaf = key[len(level) + 1 :] if level else key
        choices = keys + ([g for g in groups if "/" not in g] if not level else [])
        where = f"'{level}'" if level else "the top level"
        listed = f": {where} has {', '.join(sorted(set(choices)))}" if choices else ""
        near = _nearest(leaf.split(".")[0], choices)
        near = near.replace("mean ", f"mean {level}.") if level and near else near
        return f"unknown key '{key}'{listed}{near}"
    m = re.search(r"Error merging override (\S+)", text)
    if m and exc.__cause__ is not None:
        cause = str(exc.__cause__).splitlines()[0]
        return f"'{m.group(1)}': {cause}"
    return None


def compose_config(overrides, conf_dir=None):
    """Compose lfd's config from ``conf_dir`` with ``overrides``, as a stage would.

    Raises
    ------
    ConfigError
        With lfd's one-line message for a config mistake (:func:`translate`).
    """
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from .config import CONF_DIR, register_configs

    conf_dir = str(conf_dir or CONF_DIR)
    overrides = list(overrides)
    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=conf_dir, version_base="1.3"):

        def _compose(ov):
            return compose(config_name="config", overrides=list(ov))

        try:
            return _compose(overrides)
        except Exception as exc:
            msg = translate(exc, overrides, conf_dir, compose=_compose)
            if msg is None:
                raise
            raise ConfigError(msg) from exc
