"""Rope: tie a loose overhand knot tight by pulling both ends (paper 001, Table I).

World :class:`lfd.sim.rope.RopeWorld` (its parameters and their sources: :mod:`lfd.sim.params`,
section *rope*), teacher :func:`lfd.sim.rope.rope_teacher_plan`.
"""

from lfd.sim.params import ROPE_DEFAULTS, ROPE_RANGES, ROPE_TEACHER_DEFAULTS, ROPE_TEACHER_RANGES
from lfd.tasks import Metric, TaskSpec


def _world():
    from lfd.sim.rope import RopeWorld

    return RopeWorld


def _teacher():
    from lfd.sim.rope import rope_teacher_plan

    return rope_teacher_plan


SPEC = TaskSpec(
    name="rope",
    stages=("tighten",),
    metrics=(
        Metric("tighten", "loop_diameter_m", "final loop diameter", 100.0, "cm", True),
        Metric("tighten", "tension_N", "rope tension", 1.0, "N", None),
    ),
    world_defaults=ROPE_DEFAULTS,
    teacher_defaults=ROPE_TEACHER_DEFAULTS,
    ranges={**ROPE_RANGES, **ROPE_TEACHER_RANGES},
    phases={"tighten": ("reach", "tighten")},
    world_loader=_world,
    teacher_loader=_teacher,
)
