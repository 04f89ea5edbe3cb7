"""Adding a task and a method takes one module plus its conf/ files (docs/development.md).

In a copy of the repository, a toy task (``lfd/tasks/toy.py``, ``conf/task/toy.yaml``), a toy
method (``conf/method/toy_method.yaml``) and a study of both (``conf/study/toy_study.yaml``) are
added, and nothing else is touched. The CLI lists them, Hydra composes and validates a cell of
the study, and ``snakemake -n`` schedules the study's synth, warp, execute and aggregate jobs.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import copy_repo

REPO = Path(__file__).resolve().parents[1]

TOY_SPEC = '''"""Toy task: poke a sponge (a test of the task registry; no world behind it)."""

from lfd.tasks import Metric, TaskSpec


def _world():
    raise NotImplementedError("the toy task has no world")


def _teacher():
    raise NotImplementedError("the toy task has no teacher")


SPEC = TaskSpec(
    name="toy",
    stages=("poke",),
    metrics=(Metric("poke", "depth_m", "poke depth", 100.0, "cm", False),),
    world_defaults={"mode": "floating", "sponge_size_m": 0.1, "gripper_mass_kg": 6.5, "default_Kp_N_m": 1500.0},
    teacher_defaults={"push_N": 5.0},
    ranges={"sponge_size_m": (0.01, 1.0), "push_N": (0.0, 50.0)},
    world_loader=_world,
    teacher_loader=_teacher,
)
'''

TOY_TASK_YAML = """defaults:
  - toy_schema
  - _self_

name: toy
n_demos: 5
stage: null
params:
  sponge_size_m: 0.2
"""

TOY_METHOD_YAML = """defaults:
  - method_schema
  - _self_

name: toy_method
variant: method=toy_method
params:
  stiffness_N_m: 300.0
"""

TOY_STUDY_YAML = """defaults:
  - study_schema
  - _self_

name: toy_study
kind: deformable
paper: "none (a test)"
experiment: toy_study
task: toy
seeds: [0]
variants: [method=toy_method, method=kinematic]
scenes: ["default", "sponge_size_m=0.3"]
table: toy
"""


@pytest.fixture(scope="module")
def toy_repo(tmp_path_factory) -> Path:
    wd = copy_repo(tmp_path_factory.mktemp("toy"))
    (wd / "lfd" / "tasks" / "toy.py").write_text(TOY_SPEC)
    (wd / "conf" / "task" / "toy.yaml").write_text(TOY_TASK_YAML)
    (wd / "conf" / "method" / "toy_method.yaml").write_text(TOY_METHOD_YAML)
    (wd / "conf" / "study" / "toy_study.yaml").write_text(TOY_STUDY_YAML)
    return wd


def _run(wd: Path, *args, timeout=600) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")}
    env["PYTHONPATH"] = str(wd)  # the copy's lfd, not the installed one
    return subprocess.run([sys.executable, *args], cwd=wd, env=env, capture_output=True, text=True, timeout=timeout)


def test_the_cli_lists_the_new_task_method_and_study(toy_repo):
    r = _run(toy_repo, "-m", "lfd")
    lines = {ln.split(":")[0]: ln for ln in r.stdout.replace("\n  ", " ").splitlines() if ":" in ln}
    assert "toy" in lines["Tasks (task=)"].split(": ")[1].split(", "), r.stdout
    assert "toy_method" in lines["Methods (method=)"], r.stdout
    assert "toy_study" in lines["Studies (study=)"], r.stdout


def test_hydra_composes_and_validates_a_cell_of_the_new_study(toy_repo):
    code = """
from hydra import compose, initialize_config_dir
from lfd.config import CONF_DIR, register_configs, validate
from lfd.paths import cell_dir
register_configs()
with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
    cfg = compose(config_name="config", overrides=["study=toy_study", "task=toy", "method=toy_method",
                                                   "scene='sponge_size_m=0.3'", "seed=0"])
    c = validate(cfg)
print("TASK", c.task.name, c.task.params.sponge_size_m, c.task.params.push_N, c.task.params.record_dt_s)
print("METHOD", c.method.name, c.method.params["stiffness_N_m"])
print("CELL", cell_dir(cfg).name)
"""
    r = _run(toy_repo, "-c", code)
    assert r.returncode == 0, r.stderr[-3000:]
    out = dict(ln.split(" ", 1) for ln in r.stdout.splitlines() if ln.split(" ")[0] in ("TASK", "METHOD", "CELL"))
    assert out["TASK"] == "toy 0.2 5.0 0.01"  # the task's YAML over its spec's defaults, and the common keys
    assert out["METHOD"] == "toy_method 300.0"
    assert out["CELL"] == "sponge_size_m=0.3,method=toy_method,seed=0"


def test_a_value_outside_the_new_tasks_range_is_refused(toy_repo):
    code = """
from hydra import compose, initialize_config_dir
from lfd.config import CONF_DIR, register_configs, validate
register_configs()
with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
    validate(compose(config_name="config", overrides=["task=toy", "task.params.push_N=500"]))
"""
    r = _run(toy_repo, "-c", code)
    assert r.returncode != 0 and "push_N" in r.stderr and "[0, 50]" in r.stderr, r.stderr[-2000:]


@pytest.mark.workflow
def test_snakemake_schedules_the_new_study(toy_repo):
    r = _run(toy_repo, "-m", "snakemake", "-n", "--workflow-profile", "workflow/profiles/ci",
             "--config", 'overrides=["budget.studies=[toy_study]"]', timeout=900)  # fmt: skip
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    rules = {ln.split()[0] for ln in r.stdout.splitlines() if ln.strip() and ln.split()[-1].isdigit()}
    assert {"synth_toy", "warp_toy", "execute_toy_study", "aggregate_deformable"} <= rules, r.stdout[-3000:]
    shells = [ln for ln in r.stdout.splitlines() if "python -m lfd" in ln]
    assert any("synth" in s and "task=toy" in s and "task.stage=poke" in s for s in shells), shells
    assert any("method=toy_method" in s and "sponge_size_m=0.3" in s for s in shells), shells
