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


@pytest.mark.parametrize(
    "args, message",
    [
        (["table1", "method=foo"], "lfd table1: error: unknown method 'foo': choose one of force_default_gains, gmr,"),
        (["synth", "task.dept=0.01"], "lfd synth: error: unknown key 'task.dept': 'task' has demonstrator, depths_m,"),
        (["synth", "seed", "1"], "lfd synth: error: 'seed' is not an override (no '='): write seed=1"),
        (["synth", "-m", "seed=[1"], "lfd synth: error: cannot read the override 'seed=[1'"),
        (["synth", "method=lr,lwr"], "add -m (python -m lfd synth -m method=lr,lwr)"),
    ],
)
def test_cli_config_mistakes_get_one_line_of_lfd(args, message, tmp_path):
    """Hydra's own messages ("To append to your config use +...", HYDRA_FULL_ERROR) never reach the user."""
    r = _lfd(*args, f"results_dir={tmp_path / 'res'}")
    assert r.returncode == 1, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], r.stderr
    assert "HYDRA_FULL_ERROR" not in r.stderr and "append" not in r.stderr
    assert not (tmp_path / "res").exists()


def test_cli_help_lists_only_user_facing_groups_and_a_failed_run_leaves_no_directory(tmp_path):
    r = _lfd("execute", "--help")
    assert r.returncode == 0
    assert "method " in r.stdout and "gmr" in r.stdout and "sim/medium" in r.stdout
    assert "_schema" not in r.stdout and "budget_task" not in r.stdout and "hydra/launcher" not in r.stdout
    res = tmp_path / "res"
    r = _lfd("synth", "task=rope", "task.params.length_m=160", f"results_dir={res}", "tracking=off")
    assert r.returncode == 1 and "use 1.6 m" in r.stderr
    assert not res.exists()  # Hydra's run directory and the results_dir it made are gone
    res.mkdir()
    (res / "keep.txt").write_text("x")
    r = _lfd("synth", "task=rope", "task.params.length_m=160", f"results_dir={res}", "tracking=off")
    assert sorted(p.name for p in res.iterdir()) == ["keep.txt"]  # what was there stays


@pytest.mark.parametrize("pair", ["demonstrator", "sensors", "device", "medium"])
def test_sculpt_config_schemas_agree_with_the_simulator_dataclasses(pair):
    """Same fields and defaults, and the same values rejected, as the simulator's parameter classes."""
    import dataclasses

    from lfd import config
    from lfd.sim.sculpt.params import DemonstratorParams, DeviceParams, MediumParams, SensorParams

    cfg_cls, sim_cls = {
        "demonstrator": (config.DemonstratorConfig, DemonstratorParams),
        "sensors": (config.SensorConfig, SensorParams),
        "device": (config.DeviceConfig, DeviceParams),
        "medium": (config.MediumConfig, MediumParams),
    }[pair]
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
            assert rejected[0] == rejected[1], (
                f"{pair}.{name}={bad}: config rejects {rejected[0]}, simulator {rejected[1]}"
            )


# ---------------------------------------------------------------- python -m lfd batch
def _capture(monkeypatch):
    """Replace every stage by one that records the config it is given."""
    from omegaconf import OmegaConf

    import lfd.cli as cli

    seen = []

    def fake_stage(stage):
        def run(cfg, c):
            if str(cfg.method.name) == "no_such_thing":
                raise ValueError("a cell that fails")
            seen.append(OmegaConf.to_yaml(cfg, resolve=True))

        return run

    monkeypatch.setattr(cli, "_stage_fn", fake_stage)
    return seen


CELLS = [
    ["method=ours", "scene='length_m=1.3'"],
    ["method=ours", "method.params.sigma=0.3", "method.variant='method=ours,sigma=0.3'", "scene='length_m=1.6'"],
]


def test_a_batched_cell_gets_the_config_a_single_run_gets(monkeypatch, tmp_path):
    """`lfd batch <stage> --cell X` composes exactly what `lfd <stage> X` gives the stage
    (hydra.main), quotes and all, for every cell; the common overrides apply to each."""
    import lfd.cli as cli

    seen = _capture(monkeypatch)
    common = ["study=rope_sigma_sweep", "task=rope", "seed=2", f"results_dir={tmp_path}", "tracking=off"]
    for cell in CELLS:
        cli.main(["execute", *common, *cell])
    single = list(seen)
    seen.clear()
    argv = ["execute", *common]
    for cell in CELLS:
        argv += ["--cell", " ".join(cell)]
    assert cli.main(["batch", *argv]) == 0
    assert len(single) == len(seen) == 2
    assert seen == single
    assert "scene_cell_dir: " + str(tmp_path) + "/rope_sigma_sweep/length_m=1.6,method=ours,sigma=0.3,seed=2" in seen[1]


def test_a_failing_cell_fails_the_batch_after_the_others_ran(monkeypatch, tmp_path, capsys):
    import lfd.cli as cli

    seen = _capture(monkeypatch)
    rc = cli.main(
        [
            "batch",
            "execute",
            "study=rope_tighten",
            "task=rope",
            f"results_dir={tmp_path}",
            "tracking=off",
            "--cell",
            "method=no_such_method",
            "--cell",
            "method=ours method.name=no_such_thing",
            "--cell",
            "method=kinematic",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 1
    assert len(seen) == 1 and "name: kinematic" in seen[0]  # the third cell still ran
    assert "2 of 3 cells failed: [1, 2]" in err
    assert "no_such_method" in err  # the bad override is named
    assert "unknown method 'no_such_method': choose one of" in err  # in lfd's words


@pytest.mark.parametrize(
    "argv, message",
    [
        (["batch"], "usage: python -m lfd batch"),
        (["batch", "no-such-stage", "--cell", "seed=1"], "unknown stage 'no-such-stage'"),
        (["batch", "execute", "seed=1"], "no --cell given"),
        (["batch", "execute", "-m", "--cell", "seed=1"], "not supported in a batch"),
        (["batch", "execute", "--cell"], "--cell needs a value"),
    ],
)
def test_batch_usage_errors_say_what_to_change(argv, message, capsys):
    import lfd.cli as cli

    rc = cli.main(argv)
    out = capsys.readouterr()
    assert message in out.out + out.err
    assert rc == (0 if argv == ["batch"] else 2)


def test_stages_use_one_blas_thread_unless_told_otherwise():
    """A stage run by hand computes what the workflow's job (Snakemake: `threads` = 1) computes."""
    import os

    code = (
        "import lfd.cli, numpy, threadpoolctl; "
        "print(os.environ['OPENBLAS_NUM_THREADS'], max(i['num_threads'] for i in threadpoolctl.threadpool_info()))"
    )
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", "import os; " + code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "1"]
    out = subprocess.run(
        [sys.executable, "-c", "import os; " + code],
        env={**env, "OPENBLAS_NUM_THREADS": "2"},
        capture_output=True,
        text=True,
    )
    assert out.stdout.split()[0] == "2"
