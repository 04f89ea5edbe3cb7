"""Structured configs (dataclasses) behind the Hydra tree in ``conf/``.

Every YAML group file extends one of these schemas, so a typo in a key, a
value of the wrong type or an out-of-range number fails when the config is
composed or validated, with a message that names the key. Types are checked
by OmegaConf during composition; ranges are checked in ``__post_init__`` when
:func:`validate` turns the composed config into these dataclasses.

This module is the only place (with :mod:`lfd.cli`) that knows about Hydra.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from .paths import (
    DEFAULT_MEDIUM,
    method_names,
    parse_scene,
    parse_variant,
    register_resolvers,
)

# the path templates' resolvers and scene parsing live in the light lfd.paths (re-exported here)
from .sim.sculpt import params as _sculpt_params
from .tasks import task_names

__all__ = [
    "LfdConfig",
    "register_configs",
    "validate",
    "cell_identity",
    "config_hash",
    "flatten",
    "CONF_DIR",
    "DEFAULT_MEDIUM",
]


def _conf_dir() -> Path:
    """The Hydra config tree: the wheel's copy (``lfd/conf``, package data) once installed,
    else the source tree's top-level ``conf/`` (a checkout or an editable install)."""
    from importlib.resources import files

    packaged = files("lfd") / "conf"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[1] / "conf"


CONF_DIR = _conf_dir()


def _positive(key: str, value, allow_zero: bool = False):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value >= 0 if allow_zero else value > 0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"config key {key} must be a finite number {bound}, got {value!r}")


_SCALAR_TYPES = {"float": float, "int": int, "bool": bool, "str": str}


def _schema_from_params(params_cls: type, key: str) -> type:
    """A structured config with the fields, defaults and range checks of a simulator dataclass.

    ``params_cls`` (e.g. :class:`lfd.sim.sculpt.params.DeviceParams`) stays the one list of fields:
    composition checks the types, and ``__post_init__`` builds ``params_cls`` so its own range
    checks run, re-raising their message under the config key (``key`` + field name).
    """
    import dataclasses
    import re

    fields = []
    for f in dataclasses.fields(params_cls):
        t = f.type if not isinstance(f.type, str) else _SCALAR_TYPES.get(f.type)
        if t is None:
            raise TypeError(f"{params_cls.__name__}.{f.name}: type {f.type!r} has no structured-config equivalent")
        fields.append((f.name, t, field(default=f.default)))

    def _post(self):
        try:
            params_cls(**{f.name: getattr(self, f.name) for f in dataclasses.fields(params_cls)})
        except (TypeError, ValueError) as exc:
            msg = re.sub(r"^\w*\.?(\w+) must", lambda m: f"config key {key}.{m.group(1)} must", str(exc))
            raise ValueError(msg) from None

    def _to_params(self):
        return params_cls(**{f.name: getattr(self, f.name) for f in dataclasses.fields(params_cls)})

    name = params_cls.__name__.replace("Params", "Config")
    return dataclasses.make_dataclass(
        name,
        fields,
        namespace={
            "__post_init__": _post,
            "to_params": _to_params,
            "__doc__": f"Config group ``{key}``: the fields of :class:`{params_cls.__module__}.{params_cls.__name__}`.",
        },
    )


# --------------------------------------------------------------------- task
# the demonstrator's and the sensors' fields, defaults and checks are those of lfd.sim.sculpt.params
# (plain dataclasses, no simulator imported)
DemonstratorConfig = _schema_from_params(_sculpt_params.DemonstratorParams, "task.demonstrator")
SensorConfig = _schema_from_params(_sculpt_params.SensorParams, "task.sensors")


@dataclass
class SculptTaskConfig:
    """Sculpting demonstrations (paper 000, Sec. IV-A): one list entry per demo."""

    name: str = "sculpt"
    depths_m: list[float] = field(default_factory=lambda: [0.008, 0.012, 0.016])
    insertion_speeds_m_s: list[float] = field(default_factory=lambda: [0.005, 0.004, 0.003])
    parallel_speeds_m_s: list[float] = field(default_factory=lambda: [0.012, 0.010, 0.008])
    parallel_length_m: float = 0.03
    demonstrator: DemonstratorConfig = field(default_factory=DemonstratorConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)

    def __post_init__(self):
        n = len(self.depths_m)
        if n < 1:
            raise ValueError("config key task.depths_m must list at least one depth")
        for k in ("insertion_speeds_m_s", "parallel_speeds_m_s"):
            if len(getattr(self, k)) != n:
                raise ValueError(
                    f"config key task.{k} has {len(getattr(self, k))} entries but task.depths_m has {n}; "
                    "give one value per demonstration"
                )
        for k in ("depths_m", "insertion_speeds_m_s", "parallel_speeds_m_s"):
            for i, v in enumerate(getattr(self, k)):
                _positive(f"task.{k}[{i}]", v)
        _positive("task.parallel_length_m", self.parallel_length_m)

    @property
    def n_demos(self) -> int:
        return len(self.depths_m)


# ---------------------------------------------------------------------- sim
def _device_medium() -> tuple[type, dict[str, type]]:
    from .sim.sculpt.params import MEDIA, DeviceParams  # plain dataclasses: no simulator is imported

    return (
        _schema_from_params(DeviceParams, "sim.device"),
        {m: _schema_from_params(cls, "sim.medium") for m, cls in MEDIA.items()},
    )


DeviceConfig, MEDIUM_SCHEMAS = _device_medium()
MediumConfig = MEDIUM_SCHEMAS[DEFAULT_MEDIUM]


@dataclass
class SculptSimConfig:
    name: str = "sculpt"
    device: DeviceConfig = field(default_factory=DeviceConfig)
    # one of MEDIUM_SCHEMAS, chosen by the group sim/medium (conf/sim/medium/<name>.yaml)
    medium: Any = MISSING


# -------------------------------------------------------------------- align
@dataclass
class AlignConfig:
    """DTW alignment of demonstrations (paper 000 Sec. IV-C; paper 001 Sec. V-B)."""

    name: str = "dtw"
    reference: int = -1  # demo index (negative counts from the end); paper 000 plans use demo 3
    features: list[str] = field(default_factory=lambda: ["x_m", "f_N"])
    window: Optional[int] = None
    znormalize: bool = True
    n_samples: Optional[int] = None  # None: keep the reference demo's length

    def __post_init__(self):
        if self.window is not None and self.window < 0:
            raise ValueError(f"config key align.window must be >= 0 or null, got {self.window}")
        if self.n_samples is not None and self.n_samples < 2:
            raise ValueError(f"config key align.n_samples must be >= 2 or null, got {self.n_samples}")
        if not self.features:
            raise ValueError("config key align.features must name at least one channel")


# ------------------------------------------------------------------- method
@dataclass
class MethodConfig:
    """A force-policy method: estimator name, fixed params, and a CV grid.

    ``cv_grid`` maps a parameter to candidate values; the value is chosen by
    leave-one-demonstration-out cross-validation on the training demos only.
    """

    name: str = MISSING
    variant: str = MISSING  # readable cell-name part, e.g. "method=gwdl,order=3"
    params: dict[str, Any] = field(default_factory=dict)
    cv_grid: dict[str, list[Any]] = field(default_factory=dict)

    def __post_init__(self):
        known = set(method_names())
        if self.name != MISSING and self.name not in known:
            raise ValueError(f"config key method.name is {self.name!r}; known methods: {sorted(known)}")
        if self.name in ("ours", "force_default_gains", "kinematic", "gmr"):
            from .settings import LearnerSettings

            try:
                LearnerSettings.from_dict(dict(self.params))
            except ValueError as exc:
                raise ValueError(f"config key method.params ({self.name}): {exc}") from None


# -------------------------------------------------------------------- study
class StudyKind(StrEnum):
    """What a study is, which decides its rules, cell names, aggregation and report (:data:`STUDY_KINDS`).

    Members are lower case, as written in ``conf/study/*.yaml`` (``kind: deformable``).
    """

    table1 = "table1"  #: paper 000 Table I: the force policies' error on the training demos
    generalize = "generalize"  #: paper 000 Tables II-III: policies executed on new plans (``variants``)
    media = "media"  #: the generalisation studies repeated per sculpting medium (``media``)
    deformable = "deformable"  #: paper 001: a deformable-object task's test scenes (``task``, ``scenes``)


@dataclass(frozen=True)
class StudyKindSpec:
    """How the workflow and the stages treat one :class:`StudyKind`.

    Parameters
    ----------
    aggregate : str
        ``"module:function"`` of the study's ``python -m lfd aggregate`` stage.
    cell_dir : str
        The ``paths`` template of a cell's directory (``conf/config.yaml``).
    table : str
        Stem of the study's Markdown table when ``study.table`` is empty (``results/<study>/<table>.md``).
    requires : tuple of str
        Study fields that must be set for this kind.
    excludes : tuple of str
        Study fields that must be empty for this kind.
    """

    aggregate: str
    cell_dir: str
    table: str
    requires: tuple[str, ...]
    excludes: tuple[str, ...] = ()


#: The one dispatch table of study kinds: rules (workflow/rules/common.smk, sculpt.smk,
#: deformable.smk), cell paths (:func:`lfd.paths.cell_dir`), aggregation (``lfd.cli``) and the
#: report (:mod:`lfd.stages.report`) read it.
STUDY_KINDS: dict[StudyKind, StudyKindSpec] = {
    StudyKind.table1: StudyKindSpec(
        "lfd.stages.sculpt:aggregate_table1", "cell_dir", "table1", ("methods",), ("task", "variants", "media")
    ),
    StudyKind.generalize: StudyKindSpec(
        "lfd.stages.sculpt_aggregate:aggregate_generalize", "cell_dir", "table", ("variants",), ("task", "media")
    ),
    StudyKind.media: StudyKindSpec(
        "lfd.stages.sculpt_aggregate:aggregate_generalize", "cell_dir", "table", ("variants", "media"), ("task",)
    ),
    StudyKind.deformable: StudyKindSpec(
        "lfd.stages.deformable_report:aggregate_deformable",
        "scene_cell_dir",
        "table",
        ("task", "scenes", "variants"),
        ("media",),
    ),
}


@dataclass
class StudyConfig:
    name: str = MISSING
    kind: StudyKind = MISSING  # see StudyKind and STUDY_KINDS
    paper: str = ""
    experiment: str = MISSING  # MLflow experiment name
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])
    methods: list[str] = field(default_factory=lambda: ["lr"])
    # generalisation studies: method variants (cell-name parts) and the plan grid
    variants: list[str] = field(default_factory=list)
    scales_n: list[float] = field(default_factory=lambda: [1.0])
    scales_p: list[float] = field(default_factory=lambda: [1.0])
    table: str = ""
    params: dict[str, Any] = field(default_factory=dict)
    # deformable-object studies (paper 001): the task, its test scenes (each a
    # set of task.params overrides, "key=value[,key=value]"), the stages run
    # per episode and the voxel size of the clouds given to TPS-RPM
    task: str = ""
    scenes: list[str] = field(default_factory=list)
    stages: list[str] = field(default_factory=list)
    voxel_m: Optional[float] = None
    # sculpting studies over media: names of conf/sim/medium/<name>.yaml, one column each
    media: list[str] = field(default_factory=list)

    def __post_init__(self):
        if self.kind != MISSING:
            self._check_kind()
        for i, m in enumerate(self.media):
            if not (CONF_DIR / "sim" / "medium" / f"{m}.yaml").exists():
                known = sorted(p.stem for p in (CONF_DIR / "sim" / "medium").glob("*.yaml"))
                raise ValueError(f"config key study.media[{i}] is {m!r}; known media (conf/sim/medium): {known}")
        for i, sc in enumerate(self.scenes):
            parse_scene(sc, f"study.scenes[{i}]")
        if self.voxel_m is not None:
            _positive("study.voxel_m", self.voxel_m)
        for key in ("scales_n", "scales_p"):
            for i, v in enumerate(getattr(self, key)):
                _positive(f"study.{key}[{i}]", v)
        for v in self.variants:
            parse_variant(v)
        if not self.seeds:
            raise ValueError("config key study.seeds must list at least one seed")
        for s in self.seeds:
            if not isinstance(s, int) or s < 0:
                raise ValueError(f"config key study.seeds must hold integers >= 0, got {s!r}")

    def _check_kind(self):
        """The fields the study's kind needs are set, those it has none of are empty (:data:`STUDY_KINDS`)."""
        spec = STUDY_KINDS[StudyKind(self.kind)]
        for key in spec.requires:
            if not getattr(self, key):
                raise ValueError(f"config key study.{key} must be set for a study of kind {self.kind} ({self.name})")
        for key in spec.excludes:
            if getattr(self, key):
                raise ValueError(
                    f"config key study.{key} is set, but a study of kind {self.kind} has none ({self.name}): "
                    f"remove it or set study.kind to the kind it means ({', '.join(k.value for k in StudyKind)})"
                )


# ----------------------------------------------------------------- tracking
@dataclass
class TrackingConfig:
    enabled: bool = True
    tracking_uri: str = "sqlite:///results/mlflow.db"
    artifact_dir: str = "results/mlartifacts"
    git_rev: Optional[str] = None


# ------------------------------------------------------------------- budget
@dataclass
class BudgetConfig:
    name: str = "full"
    description: str = ""
    # studies this budget reproduces (None: every study in the top-level ``studies``)
    studies: Optional[list[str]] = None
    # the results root of this budget (the default of ``results_dir``): each budget has its
    # own, so a file made under one budget is never taken as up to date by another
    results_dir: str = "results"


@dataclass
class LfdConfig:
    task: Any = MISSING
    sim: Any = MISSING
    align: AlignConfig = field(default_factory=AlignConfig)
    method: MethodConfig = field(default_factory=MethodConfig)
    study: StudyConfig = field(default_factory=StudyConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    seed: int = 0
    results_dir: str = "results"
    # a deformable cell copied from the identical cell computed once for several studies (its
    # directory; set by the workflow, docs/development.md): copied and checked, not computed
    share_from: str = ""
    studies: list[str] = field(default_factory=lambda: ["sculpt_table1"])
    scene: str = "default"
    # aggregate a study over the cells that exist so far (its tables then say "incomplete")
    aggregate_partial: bool = False
    paths: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        parse_scene(self.scene, "scene")
        if self.budget.studies is not None:
            unknown = sorted(set(self.budget.studies) - set(self.studies))
            if unknown:
                raise ValueError(f"config key budget.studies names {unknown}, which are not in studies: {self.studies}")
        if self.seed < 0:
            raise ValueError(f"config key seed must be >= 0, got {self.seed}")


def _deformable_task_schema(task: str) -> type:
    """A structured config for a PyBullet task, generated from its defaults.

    Field types come from the task's spec (:func:`lfd.tasks.get_task`; so a size given
    as a string fails, naming the key) and ranges are checked in
    ``__post_init__``: a parameter whose default is positive must stay > 0, one
    whose default is 0 must stay >= 0.
    """
    import dataclasses

    from .tasks import get_task  # plain data: no simulator, no pybullet

    spec = get_task(task)
    defaults = spec.defaults
    ranges = spec.ranges

    def _ftype(v):
        if isinstance(v, bool):
            return bool
        if isinstance(v, int):
            return int
        if isinstance(v, float):
            return float
        if isinstance(v, (list, tuple)):
            return list[float]
        return str

    fields = []
    for k, v in defaults.items():
        default = list(v) if isinstance(v, (list, tuple)) else v
        if isinstance(default, list):
            fields.append((k, _ftype(v), field(default_factory=lambda d=default: list(d))))
        else:
            fields.append((k, _ftype(v), field(default=v)))

    def _post(self):
        from .sim.params import check_ranges

        check_ranges({k: getattr(self, k) for k in defaults}, ranges)
        for k, v in defaults.items():
            val = getattr(self, k)
            if isinstance(v, bool) or isinstance(v, str):
                continue
            vals = val if isinstance(val, (list, tuple)) else [val]
            refs = v if isinstance(v, (list, tuple)) else [v]
            for i, (x, r) in enumerate(zip(vals, refs)):
                key = f"task.params.{k}" + (f"[{i}]" if isinstance(val, (list, tuple)) else "")
                if r > 0:
                    _positive(key, x)
                elif r == 0:
                    _positive(key, x, allow_zero=True)

    params_cls = dataclasses.make_dataclass(f"{task.capitalize()}Params", fields, namespace={"__post_init__": _post})
    stages = spec.stages

    def _task_post(self):
        if self.n_demos < 1:
            raise ValueError(f"config key task.n_demos must be >= 1, got {self.n_demos}")
        if self.stage is not None and self.stage not in stages:
            raise ValueError(f"config key task.stage is {self.stage!r}; {task} has stages {list(stages)}")

    return dataclasses.make_dataclass(
        f"{task.capitalize()}TaskConfig",
        [
            ("name", str, field(default=task)),
            ("n_demos", int, field(default=5)),
            ("stage", Optional[str], field(default=None)),
            ("params", params_cls, field(default_factory=params_cls)),
        ],
        namespace={"__post_init__": _task_post},
    )


TASK_SCHEMAS: dict[str, type] = {"sculpt": SculptTaskConfig}
for _t in task_names():  # every task of lfd/tasks/
    TASK_SCHEMAS[_t] = _deformable_task_schema(_t)
SIM_SCHEMAS: dict[str, type] = {"sculpt": SculptSimConfig}


def register_configs() -> None:
    """Register the schemas with Hydra's ConfigStore (idempotent)."""
    register_resolvers()
    cs = ConfigStore.instance()
    cs.store(name="lfd_schema", node=LfdConfig)
    for name, node in TASK_SCHEMAS.items():
        cs.store(group="task", name=f"{name}_schema", node=node)
    for name, node in SIM_SCHEMAS.items():
        cs.store(group="sim", name=f"{name}_schema", node=node)
    for name, node in MEDIUM_SCHEMAS.items():
        cs.store(group="sim/medium", name=f"{name}_schema", node=node)
    cs.store(group="align", name="align_schema", node=AlignConfig)
    cs.store(group="method", name="method_schema", node=MethodConfig)
    cs.store(group="study", name="study_schema", node=StudyConfig)
    cs.store(group="tracking", name="tracking_schema", node=TrackingConfig)
    cs.store(group="budget", name="budget_schema", node=BudgetConfig)


def validate(cfg: DictConfig) -> LfdConfig:
    """Instantiate the composed config as dataclasses (runs all range checks).

    Raises
    ------
    ValueError
        With the offending key in the message.
    """
    try:
        obj = OmegaConf.to_object(cfg)
    except Exception as exc:  # omegaconf's ValidationError etc.
        raise ValueError(f"invalid configuration: {exc}") from exc
    return obj


def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten nested dicts/lists into ``{"a.b.c": value}`` (for MLflow params)."""
    if isinstance(d, DictConfig):
        d = OmegaConf.to_container(d, resolve=True)
    out: dict[str, Any] = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}{k}."))
    elif isinstance(d, list) and d and all(isinstance(v, dict) for v in d):
        for i, v in enumerate(d):
            out.update(flatten(v, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = d
    return out


#: top-level fields that cannot change a result: where it lands, its tracking, the study list, Hydra's
#: own, and the cell a copy is taken from (``share_from``)
_NOT_IDENTITY = ("tracking", "paths", "results_dir", "studies", "hydra", "share_from")

#: the study fields that change what a deformable cell computes: its task, the stages it runs and
#: the voxel size of the registration's clouds (the registration's own settings,
#: ``study.params.registration``, and the study's first seed, whose cells render their figures,
#: count too); the others name the study and list or report its cells
CELL_STUDY_FIELDS = ("task", "stages", "voxel_m")


def cell_identity(cfg: Any) -> str:
    """What made a deformable cell: :func:`config_hash` of its config with ``study`` cut to
    :data:`CELL_STUDY_FIELDS` (and ``params.registration``, ``seeds[0]``).

    Two studies' cells of equal identity compute the same numbers and files, so the workflow
    computes them once (``workflow/rules/deformable.smk``) and each study copies the cell
    (``share_from``), checking this identity.
    """
    c = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    study = c.get("study") or {}
    cut = {k: study.get(k) for k in CELL_STUDY_FIELDS}
    cut["registration"] = (study.get("params") or {}).get("registration")
    cut["first_seed"] = (study.get("seeds") or [None])[0]
    return config_hash({**c, "study": cut})


def config_hash(cfg: Any, keys: tuple[str, ...] | None = None) -> str:
    """Stable short hash of (part of) a config; identifies a cell for dedup."""
    if isinstance(cfg, DictConfig):
        c = OmegaConf.to_container(cfg, resolve=True)
    else:
        c = cfg
    if keys is not None:
        c = {k: c.get(k) for k in keys}
    c = {k: v for k, v in c.items() if k not in _NOT_IDENTITY} if isinstance(c, dict) else c
    if isinstance(c, dict) and isinstance(c.get("budget"), dict):  # where results land is not what made them
        c = {**c, "budget": {k: v for k, v in c["budget"].items() if k != "results_dir"}}
    return hashlib.sha1(json.dumps(c, sort_keys=True, default=str).encode()).hexdigest()[:12]
