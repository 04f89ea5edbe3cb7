"""Names of the files the stages read and write: the one place that builds a cell's path.

The templates are the composed config's ``paths`` (``conf/config.yaml``: ``cell_dir``,
``scene_cell_dir``, ``warped_dir``, ...). This module holds the resolvers those templates
call (:func:`scene_label`, :func:`medium_dir`, :func:`cell_medium`) and the functions that
resolve a template for another seed, test scene, method variant or medium
(:func:`path_for`, :func:`cell_dir`). The stages and the Snakemake rules
(``workflow/rules/common.smk``) both call them, so a job writes exactly the files its rule
declares. A Snakemake wildcard (``"{seed}"``, ``"{scene}"``) passes through unchanged.

Imports only omegaconf (no Hydra, no simulator): cheap for every job that composes a config.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

__all__ = [
    "DEFAULT_MEDIUM",
    "method_names",
    "parse_scene",
    "scene_label",
    "scene_override",
    "parse_variant",
    "method_variant",
    "medium_dir",
    "cell_medium",
    "register_resolvers",
    "template",
    "path_for",
    "cell_dir",
    "study_media",
    "aggregate_aligned_paths",
    "study_cell_dirs",
]

#: Medium of the sculpting world when none is chosen (conf/sim/sculpt.yaml's default); its
#: results keep the paths without a ``medium=`` part.
DEFAULT_MEDIUM = "clay"


# ------------------------------------------------------------------ scenes
def parse_scene(scene: Any, key: str = "scene") -> dict[str, float]:
    """Task-parameter overrides of a test scene: ``"width_m=0.76,height_m=0.45"`` ->
    ``{"width_m": 0.76, "height_m": 0.45}``; a mapping is checked and returned.

    Values must be numbers (a size given as a string fails, naming the key).
    """
    if isinstance(scene, str):
        if scene in ("", "default"):
            return {}
        out = {}
        for part in scene.split(","):
            k, sep, v = part.partition("=")
            if not sep or not k:
                raise ValueError(f"config key {key}: {scene!r} is not of the form 'param=value[,param=value]'")
            try:
                out[k.strip()] = float(v)
            except ValueError:
                raise ValueError(f"config key {key}: value of {k!r} must be a number, got {v!r}") from None
        return _positive_sizes(out, key)
    items = dict(scene or {})
    for k, v in items.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"config key {key}.{k} must be a number, got {v!r}")
    return _positive_sizes({str(k): float(v) for k, v in items.items()}, key)


def _positive_sizes(d: dict[str, float], key: str) -> dict[str, float]:
    """A scene's overrides are sizes: each must be a finite number > 0."""
    for k, v in d.items():
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"config key {key}: {k} must be a size > 0, got {v:g}")
    return d


def scene_override(label: str) -> str:
    """Hydra override of a scene label: ``length_m=1.6`` -> ``scene='length_m=1.6'``."""
    parse_scene(label)
    return f"scene='{label}'"


def scene_label(scene: Any) -> str:
    """Directory-name part of a scene: ``{"length_m": 1.6}`` -> ``length_m=1.6``; ``{}`` -> ``default``."""
    if isinstance(scene, str) and scene.startswith("{") and scene.endswith("}"):
        return scene  # a Snakemake wildcard ("{scene}") passes through path templates
    d = parse_scene(scene)
    return ",".join(f"{k}={v:g}" for k, v in d.items()) or "default"


# ---------------------------------------------------------------- variants
def method_names(conf_dir: str | Path | None = None) -> tuple[str, ...]:
    """The methods a variant may name: the files of the config group ``conf/method/`` (force
    policies of paper 000, execution methods of paper 001 and their options such as
    ``ours_pfactor``), in name order. Adding a method is adding its file there (docs/development.md)."""
    if conf_dir is None:
        from .config import CONF_DIR as conf_dir
    return tuple(sorted(p.stem for p in (Path(conf_dir) / "method").glob("*.yaml")))


def parse_variant(variant: str) -> list[str]:
    """Hydra overrides of a method variant: ``"method=gwdl,order=3"`` ->
    ``["method=gwdl", "method.params.order=3"]``."""
    parts = [p for p in str(variant).split(",") if p]
    kv = [p.split("=", 1) for p in parts]
    if not kv or kv[0][0] != "method" or any(len(p) != 2 for p in kv):
        raise ValueError(f"config key study.variants: {variant!r} is not of the form 'method=<name>[,key=value...]'")
    known = set(method_names())
    if kv[0][1] not in known:
        raise ValueError(
            f"config key study.variants: unknown method {kv[0][1]!r} in {variant!r}; known: {sorted(known)}"
        )
    return [f"method={kv[0][1]}"] + [f"method.params.{k}={v}" for k, v in kv[1:]]


def method_variant(method: str, conf_dir: str | Path) -> str:
    """Cell-name part of a method group at its defaults: ``method.variant`` of
    ``<conf_dir>/method/<method>.yaml`` (``gwdl`` -> ``"method=gwdl,order=3"``)."""
    f = Path(conf_dir) / "method" / f"{method}.yaml"
    if not f.exists():
        known = sorted(p.stem for p in (Path(conf_dir) / "method").glob("*.yaml"))
        raise ValueError(f"unknown method {method!r}: no {f}; known: {known}")
    return str(OmegaConf.load(f).variant)


# ------------------------------------------------------------------- media
def medium_dir(task: str, medium: str) -> str:
    """Path part of a sculpting medium: ``""`` for the default clay (and every other task),
    ``"medium=<name>/"`` otherwise (a Snakemake wildcard ``{medium}`` passes through)."""
    return "" if task != "sculpt" or medium == DEFAULT_MEDIUM else f"medium={medium}/"


def cell_medium(medium: str, media: Any) -> str:
    """Cell-name part of a medium: ``"medium=<name>,"`` in a study over media (``study.media``)
    or for a medium other than the default; ``""`` otherwise."""
    return f"medium={medium}," if (media or medium != DEFAULT_MEDIUM) else ""


def robot_default_gain(which: str) -> float:
    """The robot's default Cartesian gain (``"Kp_N_m"`` or ``"Kv_N_s_m"``), the one value
    :data:`lfd.sim.params.DEFAULT_KP_N_M` / ``DEFAULT_KV_N_S_M``: the ``${robot_default_gain:...}``
    resolver of ``conf/method/*.yaml``, where a task (the sculpting device) sets no gains of its own."""
    from .sim.params import DEFAULT_KP_N_M, DEFAULT_KV_N_S_M

    gains = {"Kp_N_m": DEFAULT_KP_N_M, "Kv_N_s_m": DEFAULT_KV_N_S_M}
    if which not in gains:
        raise ValueError(f"robot_default_gain: unknown gain {which!r}; known: {sorted(gains)}")
    return gains[which]


def register_resolvers() -> None:
    """Register the OmegaConf resolvers the config uses (idempotent)."""
    for name, fn in (
        ("scene_label", scene_label),
        ("medium_dir", medium_dir),
        ("cell_medium", cell_medium),
        ("robot_default_gain", robot_default_gain),
    ):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)


# ------------------------------------------------------------------- paths
_REF = re.compile(r"\$\{(?:oc\.select:)?(\.*[A-Za-z_][\w.]*)")


def _select(c: Any, dotted: str) -> tuple[bool, Any]:
    node = c
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return False, None
        node = node[part]
    return True, node


def _put(c: dict, dotted: str, value: Any) -> None:
    *parents, leaf = dotted.split(".")
    node = c
    for p in parents:
        node = node.setdefault(p, {})
    node[leaf] = value


def _replaced(c: dict, dotted: str, value: Any) -> dict:
    """A copy of ``c`` with ``dotted`` set to ``value``; ``c`` is unchanged (the dicts on the
    way to the key are copied, the rest is shared)."""
    *parents, leaf = dotted.split(".")
    root = node = dict(c)
    for p in parents:
        child = node.get(p)
        node[p] = child = dict(child) if isinstance(child, dict) else {}
        node = child
    node[leaf] = value
    return root


# Containers of read-only configs, by id (with the config, so the id is not reused): a read-only
# config cannot change, and a Snakemake DAG names hundreds of cells of each of its configs.
_CONTAINERS: dict[int, tuple[DictConfig, dict]] = {}


# The pruned configs of templates of read-only configs, by (config id, key, value names).
_PRUNED: dict[tuple, tuple[DictConfig, DictConfig]] = {}


def _container(cfg: DictConfig) -> dict:
    """``cfg`` as an unresolved container without ``hydra`` (not to be modified)."""
    hit = _CONTAINERS.get(id(cfg))
    if hit is not None and hit[0] is cfg:
        return hit[1]
    c = OmegaConf.to_container(cfg, resolve=False)
    c.pop("hydra", None)
    if OmegaConf.is_readonly(cfg):
        _CONTAINERS[id(cfg)] = (cfg, c)
    return c


def _pruned(c: dict, key: str) -> dict:
    """The part of a config container that ``paths.<key>`` interpolates (recursively): the
    template string and every value it refers to (``${a.b}``, ``${oc.select:a.b,default}``,
    the arguments of the path resolvers). Resolving it gives what the whole config gives."""
    out: dict = {}
    todo = [f"paths.{key}"]
    seen = set()
    while todo:
        k = todo.pop()
        if k in seen:
            continue
        seen.add(k)
        found, v = _select(c, k)
        if not found:  # a resolver's name, or an oc.select whose default applies
            continue
        _put(out, k, copy.deepcopy(v))  # ``c`` may be a shared container: never write into it
        for where, s in _strings(v, k):
            for ref in _REF.findall(s):
                dots = len(ref) - len(ref.lstrip("."))
                if dots:  # relative (``${.params.order}``): from the node holding the string
                    parent = where.split(".")[:-1]
                    parent = parent[: len(parent) - (dots - 1)] if dots > 1 else parent
                    ref = ".".join([*parent, ref[dots:]])
                todo.append(ref)
    return out


def _strings(v: Any, where: str):
    """``(dotted key, string)`` of every string in a container value."""
    if isinstance(v, str):
        yield where, v
    elif isinstance(v, dict):
        for k, x in v.items():
            yield from _strings(x, f"{where}.{k}")
    elif isinstance(v, (list, tuple)):
        for i, x in enumerate(v):
            yield from _strings(x, f"{where}.{i}")


def template(cfg: DictConfig, key: str, **values: Any) -> str:
    """``cfg.paths.<key>`` resolved with some config values replaced (dotted keys), as a string.

    ``template(cfg, "cell_dir", seed="{seed}", **{"method.variant": "{variant}"})`` gives a
    Snakemake pattern; ``template(cfg, "aligned", seed=3, **{"sim.medium.name": "viscoelastic"})``
    another seed's and medium's file.

    Only the values the template refers to are resolved (:func:`_pruned`), so naming hundreds of
    cells (a Snakemake DAG) costs milliseconds each, not a copy of the whole config.
    """
    register_resolvers()
    plain = all(isinstance(v, (str, int, float)) and not (isinstance(v, str) and "${" in v) for v in values.values())
    if plain and OmegaConf.is_readonly(cfg):
        # the same template of one read-only config, again with other plain values: the part of
        # the config it interpolates is the same, so it is built once and only the values are set
        k = (id(cfg), key, tuple(values))
        hit = _PRUNED.get(k)
        if hit is None or hit[0] is not cfg:
            hit = _PRUNED[k] = (cfg, OmegaConf.create(_pruned(_with_values(_container(cfg), values), key)))
        pruned = hit[1]
        for name, v in values.items():
            OmegaConf.update(pruned, name, v, merge=False)
        return str(pruned.paths[key])
    return str(OmegaConf.create(_pruned(_with_values(_container(cfg), values), key)).paths[key])


def _with_values(c: dict, values: dict[str, Any]) -> dict:
    for k, v in values.items():
        c = _replaced(c, k, v)
    return c


def path_for(cfg: DictConfig, key: str, **values: Any) -> Path:
    """:func:`template` as a :class:`~pathlib.Path`: the one way a stage (and its Snakemake
    rule) names another cell's, seed's, scene's or medium's files."""
    return Path(template(cfg, key, **values))


def cell_dir(
    cfg: DictConfig,
    *,
    variant: str | None = None,
    seed: Any = None,
    scene: Any = None,
    medium: str | None = None,
    as_template: bool = False,
) -> Path | str:
    """Directory of one cell of ``cfg``'s study; unset parts are ``cfg``'s own.

    A deformable-object study (``study.kind: deformable``) names a cell by its test scene, method
    variant and seed (``paths.scene_cell_dir``: ``length_m=1.6,method=ours,seed=0``); a
    sculpting study by its medium (in a study over media or another medium than the default),
    variant and seed (``paths.cell_dir``: ``medium=viscoelastic,method=gwdl,order=3,seed=0``).

    Parameters
    ----------
    variant : str, optional
        Method variant (``method.variant``), e.g. ``"method=ours,sigma=0.3"``.
    seed : int or str, optional
    scene : str or mapping, optional
        Test scene in any form :func:`parse_scene` reads (deformable studies only).
    medium : str, optional
        Sculpting medium (``sim.medium.name``).
    as_template : bool
        Return the unnormalised string (a Snakemake pattern when parts are ``"{wildcards}"``).
    """
    values: dict[str, Any] = {}
    if variant is not None:
        values["method.variant"] = variant
    if seed is not None:
        values["seed"] = seed
    if medium is not None:
        values["sim.medium.name"] = medium
    from .config import STUDY_KINDS, StudyKind

    kind = OmegaConf.select(cfg, "study.kind", default=None)
    key = STUDY_KINDS[StudyKind(str(kind))].cell_dir if kind else "cell_dir"
    deformable = key == "scene_cell_dir"
    if scene is not None:
        if not deformable:
            raise ValueError(
                f"study {OmegaConf.select(cfg, 'study.name')} is not a deformable-object study: its cells "
                "have no test scene"
            )
        values["scene"] = scene_label(scene)
    s = template(cfg, key, **values)
    return s if as_template else Path(s)


# ------------------------------------------------- sculpting studies' cells
def study_media(cfg: DictConfig) -> list[str]:
    """The media of a study (``study.media``), or the configured medium."""
    return [str(m) for m in (cfg.study.media or [])] or [str(cfg.sim.medium.name)]


def aggregate_aligned_paths(cfg: DictConfig) -> list[str]:
    """Aligned demos a generalisation study's aggregate reads (for its figures): those of
    the study's first seed (``study.seeds[0]``), in each of its media. Snakemake declares
    exactly these (workflow/rules/sculpt.smk), so the job and the DAG agree."""
    s0 = int(cfg.study.seeds[0])
    return [str(path_for(cfg, "aligned", seed=s0, **{"sim.medium.name": m})) for m in study_media(cfg)]


def study_cell_dirs(cfg: DictConfig) -> list[tuple[str, str, int, Path]]:
    """``(medium, variant, seed, cell_dir)`` of every cell of a generalisation study."""
    return [
        (m, v, int(s), cell_dir(cfg, medium=m, variant=v, seed=int(s)))
        for m in study_media(cfg)
        for v in cfg.study.variants
        for s in cfg.study.seeds
    ]
