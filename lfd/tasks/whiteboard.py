"""Whiteboard: erase seeded ink marks with a held eraser (paper 001, Sec. VII).

World :class:`lfd.sim.whiteboard.WhiteboardWorld` (parameters and sources: :mod:`lfd.sim.params`,
section *whiteboard*), teacher :func:`lfd.sim.whiteboard.whiteboard_teacher_plan`.
"""

from lfd.sim.params import BOARD_DEFAULTS, BOARD_RANGES, BOARD_TEACHER_DEFAULTS, BOARD_TEACHER_RANGES
from lfd.tasks import Metric, TaskSpec


def _world():
    from lfd.sim.whiteboard import WhiteboardWorld

    return WhiteboardWorld


def _teacher():
    from lfd.sim.whiteboard import whiteboard_teacher_plan

    return whiteboard_teacher_plan


SPEC = TaskSpec(
    name="whiteboard",
    stages=("erase",),
    metrics=(
        Metric("erase", "erased_fraction", "erased fraction", 1.0, "-", False),
        Metric("erase", "mean_normal_force_N", "eraser's normal force (mean while wiping)", 1.0, "N", None),
    ),
    world_defaults=BOARD_DEFAULTS,
    teacher_defaults=BOARD_TEACHER_DEFAULTS,
    ranges={**BOARD_RANGES, **BOARD_TEACHER_RANGES},
    phases={"erase": ("reach", "erase")},
    world_loader=_world,
    teacher_loader=_teacher,
)
