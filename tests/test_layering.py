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
LIGHT_SIM = {"lfd.sim", "lfd.sim.params", "lfd.sim.sculpt", "lfd.sim.sculpt.params"}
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


def test_each_task_is_declared_once_in_its_spec():
    """A task's spec (lfd/tasks/<task>.py) is the one list of its parameters and stages: the world it
    loads uses the same tables, and the config schema lfd.config builds has exactly its keys."""
    import dataclasses

    from lfd.config import TASK_SCHEMAS
    from lfd.sim.params import COMMON
    from lfd.tasks import registry

    specs = registry()
    assert set(specs) == {p.stem for p in (REPO / "conf" / "task").glob("*.yaml")} - {"sculpt"}
    for name, spec in specs.items():
        world = spec.world
        assert world.kind == spec.schema_kind, name
        assert getattr(world, "defaults", spec.world_defaults) is spec.world_defaults, name
        assert callable(spec.teacher), name
        assert list(spec.defaults) == [*spec.world_defaults, *spec.teacher_defaults, *COMMON], name
        params_cls = {f.name: f for f in dataclasses.fields(TASK_SCHEMAS[name])}["params"].default_factory
        assert [f.name for f in dataclasses.fields(params_cls)] == list(spec.defaults), name
        assert set(spec.ranges) <= set(spec.defaults), name


def test_the_controllers_are_plain_arrays():
    """lfd.control (the control laws the worlds call) imports numpy only: no simulator, no pybullet."""
    mods = _modules_after("import lfd.control")
    assert not [m for m in mods if m.startswith(("pybullet", "scipy", "lfd.sim", "lfd.experiments"))]
