"""Towel: straighten a crumpled towel by its corners, then fold it (paper 001, Sec. VII).

World :class:`lfd.sim.towel.TowelWorld` (parameters and sources: :mod:`lfd.sim.params`, section
*towel*), teacher :func:`lfd.sim.towel.towel_teacher_plan`; two stages, a demo and a plan each.
"""

from lfd.sim.params import TOWEL_DEFAULTS, TOWEL_RANGES, TOWEL_TEACHER_DEFAULTS, TOWEL_TEACHER_RANGES
from lfd.tasks import Metric, TaskSpec


def _world():
    from lfd.sim.towel import TowelWorld

    return TowelWorld


def _teacher():
    from lfd.sim.towel import towel_teacher_plan

    return towel_teacher_plan


SPEC = TaskSpec(
    name="towel",
    stages=("straighten", "fold"),
    metrics=(
        Metric("straighten", "coverage", "coverage after stage 1", 1.0, "-", False),
        Metric(
            "straighten",
            "straightened",
            "straightened at the end of the stretch (held-corner span / W)",
            1.0,
            "-",
            None,
        ),
        Metric("fold", "fold_error_m", "fold error after stage 2", 100.0, "cm", True),
    ),
    world_defaults=TOWEL_DEFAULTS,
    teacher_defaults=TOWEL_TEACHER_DEFAULTS,
    ranges={**TOWEL_RANGES, **TOWEL_TEACHER_RANGES},
    phases={"straighten": ("reach", "lift", "lay", "release"), "fold": ("reach", "fold", "release")},
    world_loader=_world,
    teacher_loader=_teacher,
)
