"""Hydra config tree + CLI: typos, wrong types and bad values fail naming the key."""

import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from lfd.config import CONF_DIR, register_configs, validate

REPO = Path(__file__).resolve().parents[1]


def _compose(*overrides):
    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides))


def test_default_config_is_valid():
    c = validate(_compose())
    assert c.task.n_demos == 3 and c.sim.device.mass_kg == 40.0
    assert c.paths["demos_dir"] == "results/demos/sculpt/seed=0"


def test_ci_budget_shrinks_the_study():
    c = validate(_compose("budget=ci"))
    assert c.study.seeds == [0] and c.align.n_samples == 400 and max(c.task.depths_m) < 0.01


@pytest.mark.parametrize(
    "override, pattern",
    [
        ("task.depths_m=[0.01,-0.01,0.02]", r"task\.depths_m\[1\]"),
        ("task.depths_m=[0.01,0.0,0.02]", r"task\.depths_m\[1\]"),
        ("task.insertion_speeds_m_s=[0.005,0.004]", r"task\.insertion_speeds_m_s"),
        ("sim.device.mass_kg=-40", r"sim\.device\.mass_kg"),
        ("sim.device.dt_s=0", r"sim\.device\.dt_s"),
        ("align.window=-3", r"align\.window"),
        ("seed=-1", r"seed"),
    ],
)
def test_bad_values_name_the_key(override, pattern):
    with pytest.raises(ValueError, match=pattern):
        validate(_compose(override))


@pytest.mark.parametrize(
    "override, pattern",
    [
        ("task.dept=0.01", "dept"),  # typo
        ("task.parallel_length_m=abc", "parallel_length_m"),  # wrong type
        ("method=foo", "method/foo"),  # unknown method
        ("task=bogus", "task/bogus"),  # unknown task
    ],
)
def test_composition_errors_name_the_key(override, pattern):
    with pytest.raises(Exception) as exc:
        _compose(override)
    text = str(exc.value) + str(getattr(exc.value, "__cause__", ""))
    assert pattern in text


def _lfd(*args):
    return subprocess.run([sys.executable, "-m", "lfd", *args], cwd=REPO, capture_output=True, text=True, timeout=120)


def test_cli_help_unknown_stage_and_cfg_job():
    r = _lfd("--help")
    assert r.returncode == 0 and "synth" in r.stdout and "table1" in r.stdout
    r = _lfd("sculptify")
    assert r.returncode == 2 and "unknown stage 'sculptify'" in r.stderr
    r = _lfd("synth", "task=sculpt", "seed=2", "--cfg", "job")
    assert r.returncode == 0 and "seed: 2" in r.stdout and "mass_kg: 40.0" in r.stdout


def test_cli_bad_value_exits_nonzero_with_message(tmp_path):
    r = _lfd("synth", f"results_dir={tmp_path}", "task.parallel_length_m=-0.03")
    assert r.returncode == 1
    assert "task.parallel_length_m must be a finite number > 0" in r.stderr
    assert not (tmp_path / "demos").exists()  # nothing written


@pytest.mark.parametrize("pair", ["demonstrator", "sensors", "device", "medium"])
def test_sculpt_config_schemas_agree_with_the_simulator_dataclasses(pair):
    """Same fields and defaults, and the same values rejected, as the simulator's parameter classes."""
    import dataclasses

    from lfd import config
    from lfd.sim.sculpt import DeviceParams, MediumParams
    from lfd.sim.sculpt_teacher import DemonstratorParams, SensorParams

    cfg_cls, sim_cls = {"demonstrator": (config.DemonstratorConfig, DemonstratorParams),
                        "sensors": (config.SensorConfig, SensorParams),
                        "device": (config.DeviceConfig, DeviceParams),
                        "medium": (config.MediumConfig, MediumParams)}[pair]
    cfg_fields = {f.name: f.default for f in dataclasses.fields(cfg_cls)}
    assert cfg_fields == {f.name: f.default for f in dataclasses.fields(sim_cls)}
    for name in cfg_fields:
        for bad in (-1.0, 0.0, float("nan")):
            rejected = []
            for cls in (cfg_cls, sim_cls):
                try:
                    cls(**{name: bad})
                    rejected.append(False)
                except ValueError:
                    rejected.append(True)
            assert rejected[0] == rejected[1], f"{pair}.{name}={bad}: config rejects {rejected[0]}, simulator {rejected[1]}"
