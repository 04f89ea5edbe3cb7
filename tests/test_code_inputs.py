"""Rule code inputs are the stages' import closures (workflow/lib/lfd_code.py), checked
against facts found independently of it:

- the stage functions lfd/cli.py dispatches to (its own import statements, and the functions
  ``lfd.cli._stage_fn`` returns);
- a module planted in a copy of ``lfd/`` (imported at module level, inside a function, as a
  submodule of a package, by a relative import) is listed for the stages that reach it and only
  for them;
- the ``lfd`` modules a stage's process holds after importing its stage (``sys.modules``);
- the ``lfd`` modules every ``python -m lfd`` process of a real ``ci`` workflow run loaded
  (recorded at its exit by a ``sitecustomize`` hook, tests/conftest.py: ``ci_run``) against the
  inputs Snakemake itself reports for that job (``snakemake -n --forceall``): a stage that imports
  a module its rule does not list fails here.
"""

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "workflow" / "lib"))

from lfd_code import JOBS, job_code  # noqa: E402

TASKS = tuple(sorted(p.stem for p in (REPO / "conf" / "task").glob("*.yaml")))

#: The kinds of job and the task each one is run for in the workflow.
SCULPT_KINDS = (
    "synth-sculpt",
    "align",
    "table1",
    "aggregate-table1",
    "fit-policy",
    "generalize",
    "aggregate-generalize",
)
DEFORMABLE_KINDS = ("synth-deformable", "warp", "execute", "aggregate-deformable")
DEFORMABLE_TASKS = ("pipe", "rope", "towel", "whiteboard")


def _cases():
    out = [("init-tracking", None), ("report", None)]
    out += [(k, "sculpt") for k in SCULPT_KINDS]
    out += [(k, t) for k in DEFORMABLE_KINDS for t in DEFORMABLE_TASKS]
    return out


def _cli_stage_imports(cli: Path) -> set[str]:
    """``"lfd.stages.<module>:<name>"`` of every ``from .stages.<module> import <name>`` in lfd/cli.py."""
    out = set()
    for node in ast.walk(ast.parse(cli.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1 and (node.module or "").startswith("stages."):
            out |= {f"lfd.{node.module}:{a.name}" for a in node.names}
    return out


def test_every_stage_lfd_cli_dispatches_to_is_a_job_kind():
    """JOBS names exactly the stage functions lfd/cli.py imports to dispatch, and the stages that
    ``_stage_fn`` returns directly are those of JOBS."""
    import lfd.cli

    assert {fn for _stage, fn in JOBS.values()} == _cli_stage_imports(REPO / "lfd" / "cli.py")
    for kind, (stage, fn) in JOBS.items():
        assert stage in lfd.cli.STAGES, kind
        if stage in ("synth", "aggregate"):  # dispatched on the task / study inside lfd.cli
            continue
        f = lfd.cli._stage_fn(stage)
        assert f"{f.__module__}:{f.__name__}" == fn, kind


def _lfd_copy(tmp_path: Path) -> Path:
    shutil.copytree(REPO / "lfd", tmp_path / "lfd", ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def _append(f: Path, text: str) -> None:
    f.write_text(f.read_text() + "\n" + text + "\n")


PLANTS = {
    # (file that imports the planted module, the import statement appended to it)
    "module level, absolute": ("lfd/settings.py", "import lfd.zz_planted"),
    "inside a function": (
        "lfd/sim/joint_execution.py",
        "def _zz():\n    from lfd import zz_planted\n    return zz_planted",
    ),
    "relative, from a subpackage": ("lfd/registration/__init__.py", "from .. import zz_planted  # noqa"),
}


@pytest.mark.parametrize("how", ["module level, absolute", "inside a function", "relative, from a subpackage"])
def test_a_module_planted_in_a_stage_closure_is_listed(tmp_path, how):
    root = _lfd_copy(tmp_path)
    (root / "lfd" / "zz_planted.py").write_text("X = 1\n")
    where, stmt = PLANTS[how]
    before = {case: job_code(*case[:1], root, task=case[1], tasks=TASKS) for case in _cases()}
    _append(root / where, stmt)
    import lfd_code

    lfd_code._GRAPHS.clear()  # the copy was parsed above: parse it again
    for case in _cases():
        kind, task = case
        files = job_code(kind, root, task=task, tasks=TASKS)
        # the planted module is listed exactly where the importing file is
        assert ("lfd/zz_planted.py" in files) == (where in before[case]), (case, how)
        assert set(files) - {"lfd/zz_planted.py"} == set(before[case]), case
    # the test is not vacuous: each plant is reached by some stage, and not by every one
    reached = [c for c in _cases() if where in before[c]]
    assert reached, how


def test_another_tasks_world_is_not_a_code_input(tmp_path):
    """A module only the towel's world imports is a code input of towel jobs, not of rope jobs."""
    root = _lfd_copy(tmp_path)
    (root / "lfd" / "zz_planted.py").write_text("X = 1\n")
    _append(root / "lfd" / "sim" / "towel.py", "import lfd.zz_planted")
    for kind in DEFORMABLE_KINDS:
        assert "lfd/zz_planted.py" in job_code(kind, root, task="towel", tasks=TASKS), kind
        assert "lfd/zz_planted.py" not in job_code(kind, root, task="rope", tasks=TASKS), kind
        assert "lfd/sim/towel.py" not in job_code(kind, root, task="whiteboard", tasks=TASKS), kind


def test_the_modules_generalisation_and_execution_cells_import_are_listed():
    """The generalisation cells import lfd/experiments/sculpt.py and the derivative estimate of the
    device's sensors, lfd/align/derivatives.py, the executions lfd/settings.py: their rules' code
    inputs list them."""
    gen = job_code("generalize", REPO, task="sculpt", tasks=TASKS)
    assert {"lfd/experiments/sculpt.py", "lfd/align/derivatives.py"} <= set(gen)
    for t in DEFORMABLE_TASKS:
        assert "lfd/settings.py" in job_code("execute", REPO, task=t, tasks=TASKS), t


def _module_files(modules: dict, root: Path) -> set[str]:
    """Paths (relative to ``root``) of the ``lfd`` modules of ``name -> __file__``."""
    out = set()
    for name, f in modules.items():
        assert f, f"{name} has no source file"
        p = Path(f).resolve()
        assert (root / "lfd").resolve() in p.parents, f"{name} was loaded from {p}, not from {root / 'lfd'}"
        out.add(str(p.relative_to(root.resolve())))
    return out


def test_a_stage_process_holds_only_listed_modules():
    """What ``python -m lfd`` loads to run a stage (lfd.cli, the stage's module and, for a
    deformable task, that task's world) is listed among the code inputs of every kind of job
    that runs that stage module; one fresh process per stage module and task."""
    prog = """
import importlib, json, sys
import lfd.cli
mod, task = sys.argv[1], sys.argv[2]
importlib.import_module(mod)
if task in {deformable!r}:
    from lfd.sim.deformable import TASKS
    TASKS[task]  # the job builds its task's world
print("MODULES=" + json.dumps({{n: getattr(m, "__file__", None) for n, m in sys.modules.items()
                               if n == "lfd" or n.startswith("lfd.")}}))
""".format(deformable=DEFORMABLE_TASKS)
    groups: dict[tuple[str, str], list[str]] = {}
    for kind, task in _cases():
        groups.setdefault((JOBS[kind][1].split(":")[0], str(task)), []).append(kind)
    for (mod, task), kinds in sorted(groups.items()):
        r = subprocess.run(
            [sys.executable, "-c", prog, mod, task],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=600,
            env={**os.environ, "PYTHONPATH": str(REPO)},
        )
        assert r.returncode == 0, r.stderr[-3000:]
        line = [ln for ln in r.stdout.splitlines() if ln.startswith("MODULES=")][-1]
        have = _module_files(json.loads(line[len("MODULES=") :]), REPO)
        assert REPO.joinpath(*mod.split(".")).with_suffix(".py").relative_to(REPO).as_posix() in have
        for kind in kinds:
            t = None if task == "None" else task
            missing = have - set(job_code(kind, REPO, task=t, tasks=TASKS))
            assert not missing, f"{kind} (task {t}) imports {sorted(missing)}, not among its rule's code inputs"


# ------------------------------------------------------------------ a real workflow run


def _dry_run_jobs(wd: Path) -> list[dict]:
    """Every job of the workflow in ``wd`` as Snakemake reports it (``-n --forceall``): rule,
    inputs and log files."""
    from helpers import run_snakemake

    r = run_snakemake(wd, "-n", "--forceall")
    assert r.returncode == 0, r.stderr[-3000:]
    jobs, job = [], None
    for ln in (r.stdout + r.stderr).splitlines():
        s = ln.strip()
        if ln.startswith(("rule ", "localrule ")) and s.endswith(":"):
            job = {"rule": s.split()[1].rstrip(":"), "input": [], "log": []}
            jobs.append(job)
        elif job is not None and s.startswith(("input:", "log:")):
            key, _, rest = s.partition(":")
            job[key] = [x.strip() for x in rest.split(", ") if x.strip()]  # (paths hold commas, not ", ")
    return jobs


@pytest.mark.workflow
def test_every_module_a_real_stage_run_imported_is_a_code_input(ci_run):
    """Each ``python -m lfd`` process of the ci run (its log file names its job) loaded only
    ``lfd`` modules that Snakemake lists among that job's inputs."""
    records = [json.loads(f.read_text()) for f in sorted((ci_run / ".ci-imports").glob("*.json"))]
    assert records, "no python -m lfd process recorded its imports (tests/conftest.py: ci_run)"
    jobs = {str((ci_run / j["log"][0]).resolve()): j for j in _dry_run_jobs(ci_run) if j["log"]}
    seen_rules = set()
    for rec in records:
        job = jobs.get(str(Path(rec["stdout"]).resolve()))
        assert job is not None, f"no job logs to {rec['stdout']} ({rec['argv']})"
        seen_rules.add(job["rule"])
        if job["rule"] == "tracking_init":
            # deliberately without code inputs (workflow/rules/tracking.smk): an edit of lfd/
            # must not recreate the experiments; its cells' code inputs rerun the cells instead
            continue
        missing = _module_files(rec["modules"], ci_run) - set(job["input"])
        assert not missing, (
            f"rule {job['rule']} ({' '.join(rec['argv'][1:])}) imported {sorted(missing)}, not among its inputs"
        )
    # the ci run exercised every kind of stage
    for rule in ("synth_sculpt", "align_sculpt", "table1_cell", "table1_aggregate", "fit_policy", "report_md"):
        assert rule in seen_rules, (rule, sorted(seen_rules))
    assert any(r.startswith("execute_") for r in seen_rules) and any(r.startswith("warp_") for r in seen_rules)
    assert any(r.startswith("generalize_") for r in seen_rules) and "aggregate_deformable" in seen_rules
