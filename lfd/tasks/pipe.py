"""Pipe: wrap a rope around a pipe and pull it snug (paper 001, Sec. VII).

World :class:`lfd.sim.pipe.PipeWorld` (parameters and sources: :mod:`lfd.sim.params`, section
*pipe*; the rope's own are the rope world's), teacher :func:`lfd.sim.pipe.pipe_teacher_plan`.
"""

from lfd.sim.params import PIPE_DEFAULTS, PIPE_RANGES, PIPE_TEACHER_DEFAULTS, ROPE_TEACHER_RANGES
from lfd.tasks import Metric, TaskSpec


def _world():
    from lfd.sim.pipe import PipeWorld

    return PipeWorld


def _teacher():
    from lfd.sim.pipe import pipe_teacher_plan

    return pipe_teacher_plan


SPEC = TaskSpec(
    name="pipe",
    stages=("wrap",),
    metrics=(
        Metric("wrap", "on_pipe", "stays on the pipe", 1.0, "fraction of seeds", False),
        Metric("wrap", "slack_m", "slack", 100.0, "cm", True),
        Metric("wrap", "contact_fraction", "contact with the pipe", 1.0, "-", False),
        Metric("wrap", "tension_N", "rope tension", 1.0, "N", None),
    ),
    world_defaults=PIPE_DEFAULTS,
    teacher_defaults=PIPE_TEACHER_DEFAULTS,
    ranges={**PIPE_RANGES, **ROPE_TEACHER_RANGES},
    phases={"wrap": ("reach", "pull")},
    world_loader=_world,
    teacher_loader=_teacher,
)
