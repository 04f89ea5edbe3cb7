"""Layers point one way: composing and validating a config imports no simulator, no experiment
and none of the heavy libraries behind them."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: what a config must not pull in: the simulators (but their plain parameter modules), the
#: experiments, the stages, and the libraries they use
LIGHT_SIM = {"lfd.sim", "lfd.sim.params", "lfd.sim.sculpt_params"}
HEAVY_PREFIXES = (
    "pybullet",
    "numba",
    "scipy",
    "open3d",
    "mlflow",
    "sklearn",
    "matplotlib",
    "lfd.experiments",
    "lfd.stages",
    "lfd.policies",
    "lfd.registration",
    "lfd.align",
    "lfd.tracking",
    "lfd.impedance",
    "lfd.warped_demos",
    "lfd.plots",
)


def _modules_after(code: str) -> list[str]:
    """Modules loaded by a fresh interpreter after ``code`` (run from the repository)."""
    prog = code + "\nimport json, sys\nprint('MODULES=' + json.dumps(sorted(sys.modules)))\n"
    r = subprocess.run([sys.executable, "-c", prog], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("MODULES=")][-1]
    return json.loads(line[len("MODULES=") :])


def _heavy(mods: list[str]) -> list[str]:
    return [m for m in mods if m.startswith(HEAVY_PREFIXES) or (m.startswith("lfd.sim") and m not in LIGHT_SIM)]


def test_import_lfd_config_loads_no_simulator_or_experiment():
    mods = _modules_after("import lfd.config")
    assert "lfd.config" in mods
    assert not _heavy(mods), _heavy(mods)


@pytest.mark.parametrize(
    "overrides",
    [
        ["method=ours", "task=rope", "study=rope_tighten"],
        ["method=ours_pfactor", "task=whiteboard", "study=whiteboard_gain_prior"],
        ["method=kinematic", "task=towel", "study=towel_flatten", "scene='width_m=0.76,height_m=0.45'"],
        ["method=force_default_gains", "task=pipe", "study=rope_pipe"],
        ["method=gwdl", "task=sculpt", "study=sculpt_media", "sim/medium=viscoelastic"],
    ],
)
def test_composing_and_validating_a_config_loads_no_simulator(overrides):
    code = f"""
from hydra import compose, initialize_config_dir
from lfd.config import CONF_DIR, register_configs, validate
register_configs()
with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
    validate(compose(config_name="config", overrides={overrides!r}))
"""
    mods = _modules_after(code)
    assert not _heavy(mods), _heavy(mods)


def test_the_worlds_use_the_parameter_tables_the_config_is_built_from():
    """lfd.sim.params is the one list: each world module re-exports its dicts, and the task
    table lfd.sim.deformable uses is made of the same world and teacher defaults, in order."""
    from lfd.sim import params, pipe, robot, rope, sculpt, sculpt_params, towel, whiteboard, world
    from lfd.sim.deformable import TASKS
    from lfd.sim.params import DEFAULTS, RANGES, STAGES

    assert rope.ROPE_DEFAULTS is params.ROPE_DEFAULTS and towel.TOWEL_TEACHER_DEFAULTS is params.TOWEL_TEACHER_DEFAULTS
    assert whiteboard.BOARD_TEACHER_RANGES is params.BOARD_TEACHER_RANGES and pipe.PIPE_RANGES is params.PIPE_RANGES
    assert robot.ROBOT_DEFAULTS is params.ROBOT_DEFAULTS and robot.critical_damping is params.critical_damping
    assert world.check_ranges is params.check_ranges and sculpt.MEDIA is sculpt_params.MEDIA
    assert (DEFAULTS, RANGES, STAGES) == (params.DEFAULTS, params.RANGES, params.STAGES)
    for name, spec in TASKS.items():
        flat = {**spec.world_defaults, **spec.teacher_defaults, **params.COMMON}
        assert list(flat.items()) == list(params.DEFAULTS[name].items()), name
        assert spec.stages == params.STAGES[name] and spec.ranges == params.RANGES[name]


def test_the_controllers_are_plain_arrays():
    """lfd.control (the control laws the worlds call) imports numpy only: no simulator, no pybullet."""
    mods = _modules_after("import lfd.control")
    assert not [m for m in mods if m.startswith(("pybullet", "scipy", "lfd.sim", "lfd.experiments"))]
