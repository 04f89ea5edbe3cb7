"""The deformable-object tasks: one spec per task, each declared once, in its own module.

A task of paper 001 (rope, towel, whiteboard, pipe, ...) is a module of this package that
defines ``SPEC``, a :class:`TaskSpec`: its name, stages, the metrics its tables report (with
units and direction), its world and teacher parameters with their defaults and physical ranges,
and two loaders that import its PyBullet world (the scene builder: ``world(params, seed=...)``)
and its teacher (``teacher(world, seed, params) -> ControllerPlan``) on first use. Every list of
tasks in lfd (the config schemas of :mod:`lfd.config`, the worlds of :mod:`lfd.sim.deformable`,
the studies' metrics, the workflow's rules) is derived from :func:`registry`, which finds the
modules of this package: adding a task is adding one module here plus its ``conf/`` files (see
docs/development.md, "Adding a task").

This package is plain data: importing it loads no simulator (a spec imports its world only in
its loaders), so composing and validating a config stays light (tests/test_layering.py). A spec
module that fails to import fails loudly, naming the module.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass, field
from typing import Any, Callable

__all__ = ["Metric", "TaskSpec", "registry", "get_task", "task_names", "demo_seed", "scene_seed", "COMMON"]

from lfd.sim.params import COMMON


@dataclass(frozen=True)
class Metric:
    """One outcome a task's study tables report.

    Parameters
    ----------
    stage : str
        The stage whose outcome it is (a name of :attr:`TaskSpec.stages`).
    key : str
        The metric's key in a cell's ``metrics.json`` (``<stage>.<key>``), SI units.
    label : str
        Its name in tables.
    scale : float
        Factor from the SI value to the table's unit (100 for m -> cm).
    unit : str
        The table's unit.
    lower_is_better : bool or None
        Direction of a better outcome; None where neither is (a tension that is reported, not judged).
    """

    stage: str
    key: str
    label: str
    scale: float
    unit: str
    lower_is_better: bool | None

    def as_tuple(self) -> tuple[str, str, str, float, str, bool | None]:
        return (self.stage, self.key, self.label, self.scale, self.unit, self.lower_is_better)


@dataclass(frozen=True)
class TaskSpec:
    """Everything lfd knows about one deformable-object task, in one place.

    Parameters
    ----------
    name : str
        The task's name: ``task=<name>`` on the command line, ``conf/task/<name>.yaml``.
    stages : tuple of str
        The stages of an episode, in order (e.g. ``("straighten", "fold")``); a demo and a plan per stage.
    metrics : tuple of Metric
        The outcomes the study tables report, first the task's primary one.
    world_defaults, teacher_defaults : dict
        Flat parameters (``task.params`` keys, SI units) of the world and of its teacher, with defaults.
    ranges : dict
        ``key -> (low, high)``: the physical range the world and teacher model for each parameter.
    world_loader, teacher_loader : callable
        Return the world class (built as ``world(params, seed=..., [stage=...])``) and the teacher
        function; called on first use, so that only a job of this task imports its world.
    schema_kind : str
        The demo schema the world registers (:func:`lfd.sim.world.demo_schema`); the task's name by default.
    phases : dict
        ``stage -> phase names`` of the teacher's plan, in order (a demo's ``phase`` channel indexes
        them); a stage missing here has one phase, named after it.
    """

    name: str
    stages: tuple[str, ...]
    metrics: tuple[Metric, ...]
    world_defaults: dict[str, Any]
    teacher_defaults: dict[str, Any]
    ranges: dict[str, tuple[float, float]]
    world_loader: Callable[[], Any] = field(repr=False, compare=False)
    teacher_loader: Callable[[], Callable[..., Any]] = field(repr=False, compare=False)
    schema_kind: str = ""
    phases: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def __post_init__(self):
        if not self.stages:
            raise ValueError(f"task {self.name!r}: a task has at least one stage")
        both = set(self.world_defaults) & set(self.teacher_defaults)
        if both - set(COMMON):
            raise ValueError(f"task {self.name!r}: {sorted(both)} are both world and teacher parameters")
        for m in self.metrics:
            if m.stage not in self.stages:
                raise ValueError(f"task {self.name!r}: metric {m.key!r} of unknown stage {m.stage!r}")
        for st in self.phases:
            if st not in self.stages:
                raise ValueError(f"task {self.name!r}: phases of unknown stage {st!r}")
        if not self.schema_kind:
            object.__setattr__(self, "schema_kind", self.name)

    @property
    def defaults(self) -> dict[str, Any]:
        """Flat defaults of every ``task.params`` key: world, teacher and :data:`COMMON`."""
        return {**self.world_defaults, **self.teacher_defaults, **COMMON}

    def phase_names(self, stage: str) -> list[str]:
        """The phases of ``stage``'s plan, in order."""
        return list(self.phases.get(stage, (stage,)))

    @property
    def world(self) -> Any:
        """The world class (imports the world's module)."""
        return self.world_loader()

    @property
    def teacher(self) -> Callable[..., Any]:
        """The teacher's plan function (imports the world's module)."""
        return self.teacher_loader()


def demo_seed(seed: int, k: int) -> int:
    """Seed of demo ``k`` (its scene and its teacher) of a synthesis run with master ``seed``."""
    import numpy as np

    return int(np.random.SeedSequence([int(seed), int(k)]).generate_state(1)[0])


def scene_seed(seed: int) -> int:
    """Seed of the test scene of study seed ``seed`` (disjoint from the demo seeds: ``k = 1000``)."""
    return demo_seed(int(seed), 1000)


_REGISTRY: dict[str, TaskSpec] = {}


def registry() -> dict[str, TaskSpec]:
    """``name -> TaskSpec`` of every module of this package, in name order (imported once)."""
    if not _REGISTRY:
        found = {}
        for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
            if info.name.startswith("_"):
                continue
            mod = importlib.import_module(f"{__name__}.{info.name}")  # an error here names the module
            spec = getattr(mod, "SPEC", None)
            if not isinstance(spec, TaskSpec):
                raise TypeError(f"{mod.__name__} defines no SPEC = TaskSpec(...): every module of lfd.tasks is a task")
            if spec.name != info.name:
                raise ValueError(f"{mod.__name__}: SPEC.name is {spec.name!r}; a task's module is named after it")
            found[spec.name] = spec
        _REGISTRY.update(found)
    return dict(_REGISTRY)


def task_names() -> tuple[str, ...]:
    """The deformable-object tasks, in name order."""
    return tuple(registry())


def get_task(name: str) -> TaskSpec:
    """The spec of task ``name``; an unknown name raises ``ValueError`` listing the known ones."""
    specs = registry()
    if name not in specs:
        raise ValueError(f"unknown task {name!r}; known deformable tasks: {sorted(specs)} (modules of lfd/tasks/)")
    return specs[name]
