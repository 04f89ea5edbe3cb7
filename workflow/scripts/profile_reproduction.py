"""Where the reproduction's time goes, from Snakemake's per-job benchmark files.

Every rule has a ``benchmark:`` file (``results/benchmarks/**/*.tsv``, one row per run with
Snakemake's columns ``s  h:m:s  max_rss  max_vms  max_uss  max_pss  io_in  io_out  mean_load
cpu_time``). This script classifies each file into a study and a stage (layout of
``workflow/rules/*.smk``)::

    benchmarks/synth/<task>/<stage>,seed=<s>.tsv          synth    (shared by a task's studies)
    benchmarks/synth/sculpt/[medium=<m>/]seed=<s>.tsv      synth    (shared by the sculpt studies)
    benchmarks/warp/<task>/<scene>,seed=<s>/<stage>.tsv    warp     (shared by a task's studies)
    benchmarks/align/sculpt/[medium=<m>/]seed=<s>.tsv      align
    benchmarks/fit_policy/[medium=<m>/]<variant>,seed=<s>.tsv  fit
    benchmarks/cells/<task>/seed=<s>.tsv                  execute  (cells several studies share)
    benchmarks/<study>/<cell>.tsv                          execute (deformable), table1, generalize
    benchmarks/<study>/aggregate.tsv                       aggregate
    benchmarks/tracking_init.tsv, benchmarks/report.tsv    init-tracking, report

and prints, per study and stage and per stage, the number of jobs, the sums of wall time (``s``)
and CPU time (``cpu_time``) and the share of the fixed per-job overhead, then totals and a lower
bound of the wall time on ``--cores`` cores.

Per-job overhead is MEASURED in the same run (``--no-measure --overhead-s X`` assumes X s
instead): for each command that occurs (``python -m lfd <cmd>``) the median over ``--repeats``
runs of

* ``python -m lfd <cmd> <override> --cfg job``: interpreter start, ``lfd.cli``, Hydra, the
  structured-config registration and the config composition, without any work; plus
* the extra import time of what the command imports when it runs (``python -c "import lfd.cli,
  lfd.config, hydra, <stage modules>"`` minus ``python -c "import lfd.cli, lfd.config, hydra"``),
  e.g. ``lfd.stages.deformable, lfd.sim.deformable, lfd.experiments.deformable, mlflow`` for
  ``execute``.

A batch job (``python -m lfd batch <stage> --cell ...``: the workflow runs the cells of one study
and seed, the warps of one task and seed, the fits of one seed in one process) pays the start-up
once and one config composition per further cell (measured here too: one more ``compose`` in a
running process). Its number of cells and its CPU time come from the summary line the batch logs
(``results/logs/<same path>.log``: the process's own ``getrusage``), which replaces Snakemake's
sampled ``cpu_time`` (that sampling misses the end of a job: 12.0 s recorded for a rope cell that
used 17.2 s).

Wall and CPU time of each child come from ``time.perf_counter`` and
``resource.getrusage(RUSAGE_CHILDREN)`` (user + system). Overhead share = n_jobs x per-job
overhead CPU / CPU time of the jobs (and the same in wall time). Not counted as overhead: MLflow
run creation and logging, file I/O, figure rendering (they are part of each job's work here);
Snakemake's own scheduling and DAG time between jobs is in no benchmark file.

Lower bound of the wall time on ``--cores`` cores = max(total CPU / cores, longest dependent
chain). APPROXIMATION of the chain: per study, the sum over its stages of the longest job of
that stage, with the chain synth -> warp -> execute -> aggregate for a deformable study (the
synth and warp jobs of its task), synth -> align -> [fit ->] cell -> aggregate for a sculpting
study (every medium's jobs pooled), then + the report job, which waits for every aggregate.
The true chain goes through one seed and scene; taking each stage's longest job over-estimates it
slightly. Jobs' wall times include any wait for a core on a loaded machine.

    python workflow/scripts/profile_reproduction.py [--results results] [--out FILE] [--cores 2]
        [--repeats 3] [--no-measure --overhead-s 2.5 [--compose-s 0.5]]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path, PurePosixPath

REPO = Path(__file__).resolve().parents[2]
#: the deformable tasks: the modules of lfd/tasks/ (lfd.tasks.registry), read without importing lfd
DEFORMABLE_TASKS = tuple(sorted(p.stem for p in (REPO / "lfd" / "tasks").glob("[!_]*.py")))
STAGE_ORDER = (
    "init-tracking",
    "synth",
    "warp",
    "align",
    "fit",
    "execute",
    "table1",
    "generalize",
    "cell",
    "aggregate",
    "report",
)
COMMAND = {"fit": "fit-policy"}  # stage -> `python -m lfd` command (default: the stage's name)

# What each command imports beyond lfd.cli + lfd.config + hydra when it runs (lfd/cli.py's
# _stage_fn and the stage functions' own imports), per (stage, family).
_DEFORMABLE = ["lfd.stages.deformable", "lfd.sim.deformable"]
IMPORTS: dict[tuple[str, str], list[str]] = {
    ("synth", "deformable"): _DEFORMABLE,
    ("warp", "deformable"): _DEFORMABLE + ["lfd.experiments.deformable"],
    ("execute", "deformable"): _DEFORMABLE + ["lfd.experiments.deformable", "mlflow"],
    ("aggregate", "deformable"): ["lfd.stages.deformable_report", "lfd.plots.deformable", "mlflow"],
    ("synth", "sculpt"): ["lfd.stages.sculpt", "lfd.sim.sculpt.teacher", "lfd.plots.sculpt"],
    ("align", "sculpt"): ["lfd.stages.sculpt", "lfd.align", "lfd.plots.sculpt"],
    ("table1", "sculpt"): ["lfd.stages.sculpt", "lfd.experiments.sculpt", "lfd.plots.sculpt", "mlflow"],
    ("fit", "sculpt"): ["lfd.stages.sculpt_generalize", "lfd.experiments.sculpt_generalize"],
    ("generalize", "sculpt"): [
        "lfd.stages.sculpt_generalize",
        "lfd.experiments.sculpt_generalize",
        "lfd.stages.sculpt",
        "lfd.sim.sculpt.device",
        "mlflow",
    ],
    ("aggregate", "sculpt"): ["lfd.stages.sculpt_aggregate", "lfd.stages.sculpt", "lfd.plots.sculpt", "mlflow"],
    ("init-tracking", "workflow"): ["lfd.stages.tracking_init", "mlflow"],
    ("report", "workflow"): ["lfd.stages.report", "mlflow"],
}
BASE_IMPORTS = ["lfd.cli", "lfd.config", "hydra"]


class ProfileError(Exception):
    """A user-facing error (printed without a traceback, exit status 1)."""


@dataclass
class Job:
    """One benchmark file: a job's times (the mean over the file's rows)."""

    path: str  # relative to results/benchmarks
    study: str  # a study, "shared:<task>" (demos, warps, alignments, policies) or "workflow"
    stage: str
    family: str  # deformable, sculpt, workflow
    task: str | None
    wall_s: float
    cpu_s: float  # nan when Snakemake wrote NA
    max_rss_mb: float
    mtime: float
    n_cells: int = 1  # cells a batch job ran in its one process (python -m lfd batch), from its log

    @property
    def key(self) -> tuple[str, str]:
        return (self.stage, self.family)


# ----------------------------------------------------------------------------- reading


def study_tasks(conf_dir: Path = REPO / "conf") -> dict[str, str]:
    """``{study: task}`` from ``conf/study/*.yaml`` (the top-level ``task:`` key)."""
    out = {}
    for f in sorted((conf_dir / "study").glob("*.yaml")):
        m = re.search(r"^task:\s*([A-Za-z_]\w*)", f.read_text(), re.M)
        if m:
            out[f.stem] = m.group(1)
    return out


def _study_task(study: str, tasks: dict[str, str]) -> str | None:
    if study in tasks:
        return tasks[study]
    if study.startswith("sculpt"):
        return "sculpt"
    for t in DEFORMABLE_TASKS:
        if study.startswith(t):
            return t
    return None


def classify(rel: PurePosixPath, tasks: dict[str, str]) -> tuple[str, str, str, str | None]:
    """``(study, stage, family, task)`` of a benchmark file path relative to ``benchmarks/``."""
    parts = rel.parts
    stem = rel.stem
    if len(parts) == 1:
        stage = {"tracking_init": "init-tracking"}.get(stem, stem)
        return "workflow", stage, "workflow", None
    head = parts[0]
    if head in ("synth", "warp", "align") and len(parts) >= 3:
        task = parts[1]
        family = "sculpt" if task == "sculpt" else "deformable"
        return f"shared:{task}", head, family, task
    if head == "cells" and len(parts) >= 3:  # execute_shared_<task>: the cells several studies share
        task = re.sub(r"_\d+$", "", parts[1])  # execute_shared_<task>_<k>: the k-th group of seeds
        return f"shared:{task}", "execute", "deformable", task
    if head == "fit_policy":
        return "shared:sculpt", "fit", "sculpt", "sculpt"
    study = head
    task = _study_task(study, tasks)
    family = "sculpt" if task == "sculpt" else "deformable" if task is not None else "unknown"
    if stem == "aggregate" and len(parts) == 2:
        return study, "aggregate", family, task
    if family == "deformable":
        return study, "execute", family, task
    if family == "sculpt":
        return study, ("table1" if study == "sculpt_table1" else "generalize"), family, task
    return study, "cell", family, task


def _num(v: str) -> float:
    try:
        return float(v)
    except ValueError:
        return math.nan


def read_tsv(path: Path) -> dict[str, float]:
    """Mean of each numeric column over the rows of one Snakemake benchmark file."""
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    if len(lines) < 2:
        raise ProfileError(f"{path}: not a Snakemake benchmark file (no data row)")
    header = lines[0].split("\t")
    if "s" not in header or "cpu_time" not in header:
        raise ProfileError(f"{path}: not a Snakemake benchmark file (header {header!r} lacks 's' / 'cpu_time')")
    rows = [dict(zip(header, ln.split("\t"))) for ln in lines[1:]]
    out = {}
    for col in ("s", "cpu_time", "max_rss"):
        vals = [_num(r.get(col, "NA")) for r in rows]
        vals = [v for v in vals if not math.isnan(v)]
        out[col] = sum(vals) / len(vals) if vals else math.nan
    return out


_BATCH = re.compile(r"batch \S+: (\d+) cells, \d+ done, ([\d.]+) s wall, ([\d.]+) s CPU")


def batch_summary(log: Path) -> tuple[int, float] | None:
    """``(cells, CPU s)`` of a batch job from the last summary line ``python -m lfd batch`` logs, or None.

    The process's own CPU time (``getrusage(RUSAGE_SELF)``, start-up included) replaces Snakemake's
    ``cpu_time``, which samples the process tree and misses what runs after the last sample
    (measured: 12.0 s recorded for a rope cell that used 17.2 s of CPU)."""
    if not log.is_file():
        return None
    found = _BATCH.findall(log.read_text(errors="replace"))
    if not found:
        return None
    n, _wall, cpu = found[-1]
    return int(n), float(cpu)


def collect(results: Path, tasks: dict[str, str] | None = None) -> list[Job]:
    """Every job of ``results/benchmarks/**/*.tsv`` (a batch job's cells and CPU from its log,
    ``results/logs/<same path>.log``)."""
    bdir = Path(results) / "benchmarks"
    files = sorted(bdir.rglob("*.tsv")) if bdir.is_dir() else []
    if not files:
        raise ProfileError(
            f"no benchmark files under {bdir}/ (looked for **/*.tsv). Snakemake writes one per job "
            f"(each rule's `benchmark:`) when it runs the workflow: run `make reproduce` (or `snakemake -c2 ...`) "
            f"first, or point --results at a results directory of a finished run."
        )
    tasks = study_tasks() if tasks is None else tasks
    jobs = []
    for f in files:
        rel = PurePosixPath(f.relative_to(bdir).as_posix())
        study, stage, family, task = classify(rel, tasks)
        t = read_tsv(f)
        n_cells, cpu = 1, t["cpu_time"]
        b = batch_summary((Path(results) / "logs" / rel).with_suffix(".log"))
        if b is not None:
            n_cells, cpu = b
        jobs.append(Job(str(rel), study, stage, family, task, t["s"], cpu, t["max_rss"], f.stat().st_mtime, n_cells))
    return jobs


@dataclass
class Sharing:
    """What computing each shared cell once saved (``results/cells/<task>[_k]/<cell>,id=<hash>/``)."""

    cells: int  # shared cells, each computed once
    copies: int  # study copies of them (results/<study>/<cell>/ with the same cell_identity)
    cpu_s: float  # CPU of the jobs that computed them
    saved_cpu_s: float  # sum over cells of (job CPU / cells of the job) x (copies - 1)


def sharing_saved(results: Path, jobs: list[Job]) -> Sharing | None:
    """CPU the shared cells saved: each would otherwise run once per study that holds a copy.

    A shared job (``benchmarks/cells/<task>[_k]/seed=<s>.tsv``) computes the shared cells of one task
    and seed; its CPU is split evenly over them (start-up and world loading included, so this
    is an upper estimate: a study's own batch would pay its start-up anyway). A copy is a study's
    cell directory whose ``metrics.json`` has the shared cell's ``cell_identity`` and name.
    None when the run shared no cell."""
    results = Path(results)
    shared: dict[tuple[str, str], tuple[str, str]] = {}  # (identity, name) -> (group, seed)
    for f in sorted(results.glob("cells/*/*/metrics.json")):
        name = re.sub(r",id=[0-9a-f]+$", "", f.parent.name)
        seed = re.search(r"(?:^|,)seed=(\d+)", name)
        ident = json.loads(f.read_text()).get("cell_identity")
        if seed and ident:
            shared[(ident, name)] = (f.parent.parent.name, seed.group(1))
    if not shared:
        return None
    copies = dict.fromkeys(shared, 0)
    for f in sorted(results.glob("*/*/metrics.json")):
        if f.parts[-3] != "cells":
            key = (json.loads(f.read_text()).get("cell_identity"), f.parent.name)
            if key in copies:
                copies[key] += 1
    by_job = {}
    for j in jobs:
        parts = PurePosixPath(j.path).parts
        if len(parts) == 3 and parts[0] == "cells":
            # cells/<task>[_k]/seed=<s>: the k-th group of a task's seeds (disjoint), cells under results/cells/<task>/
            by_job[(re.sub(r"_\d+$", "", parts[1]), PurePosixPath(parts[2]).stem.removeprefix("seed="))] = j
    per_job: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for key, job_key in shared.items():
        per_job.setdefault(job_key, []).append(key)
    cpu = saved = 0.0
    for job_key, cells in per_job.items():
        j = by_job.get(job_key)
        if j is None or math.isnan(j.cpu_s):
            continue
        cpu += j.cpu_s
        saved += sum(j.cpu_s / len(cells) * max(copies[c] - 1, 0) for c in cells)
    return Sharing(len(shared), sum(copies.values()), cpu, saved)


def _sharing_line(sh: Sharing) -> str:
    return (
        f"- shared cells: {sh.cells} computed once ({_hms(sh.cpu_s)} CPU) for {sh.copies} study copies; "
        f"computing each once saved about {sh.saved_cpu_s:.0f} s of CPU ({_hms(sh.saved_cpu_s)}; "
        f"each shared job's CPU split over its cells)\n"
    )


# ----------------------------------------------------------------------------- measuring


@dataclass
class Overhead:
    """Fixed cost of one job of a command, s (wall, CPU), with its parts."""

    wall_s: float
    cpu_s: float
    cfg_wall_s: float = math.nan
    cfg_cpu_s: float = math.nan
    import_wall_s: float = math.nan
    import_cpu_s: float = math.nan
    command: str = ""
    compose_wall_s: float = 0.0  # each further cell of a batch job composes its own config
    compose_cpu_s: float = 0.0


def _timed(cmd: list[str], cwd: Path) -> tuple[float, float]:
    """Wall and CPU (user + system, from RUSAGE_CHILDREN) seconds of one child process."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise ProfileError(f"overhead measurement failed: `{' '.join(cmd)}` exited {p.returncode}:\n{p.stderr[-2000:]}")
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def _median_run(cmd: list[str], repeats: int, cwd: Path) -> tuple[float, float]:
    runs = [_timed(cmd, cwd) for _ in range(repeats)]
    return statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs)


def _override(key: tuple[str, str], jobs: list[Job]) -> list[str]:
    """A representative config override for ``--cfg job`` (the first job's task or study)."""
    j = next(j for j in jobs if j.key == key)
    if j.family == "workflow":
        return []
    if j.study.startswith("shared:"):
        return [f"task={j.task}"]
    return [f"study={j.study}"]


def measure_overhead(
    jobs: list[Job], repeats: int = 3, python: str = sys.executable, cwd: Path = REPO, log=print
) -> dict[tuple[str, str], Overhead]:
    """Measure the per-job overhead of every (stage, family) that occurs in ``jobs``."""
    keys = sorted({j.key for j in jobs if j.key in IMPORTS}, key=lambda k: (STAGE_ORDER.index(k[0]), k[1]))
    base = _median_run([python, "-c", "import " + ", ".join(BASE_IMPORTS)], repeats, cwd)
    comp = measure_compose(python, cwd) if any(j.n_cells > 1 for j in jobs) else (0.0, 0.0)
    if comp != (0.0, 0.0):
        log(f"  measured one more config composition in a batch: {comp[0]:.2f} s wall / {comp[1]:.2f} s CPU")
    out: dict[tuple[str, str], Overhead] = {}
    imports_cache: dict[tuple[str, ...], tuple[float, float]] = {}
    for key in keys:
        stage, _ = key
        cmd = [python, "-m", "lfd", COMMAND.get(stage, stage), *_override(key, jobs), "--cfg", "job"]
        cfg = _median_run(cmd, repeats, cwd)
        mods = tuple(BASE_IMPORTS + IMPORTS[key])
        if mods not in imports_cache:
            imports_cache[mods] = _median_run([python, "-c", "import " + ", ".join(mods)], repeats, cwd)
        imp = imports_cache[mods]
        iw, ic = max(0.0, imp[0] - base[0]), max(0.0, imp[1] - base[1])
        out[key] = Overhead(cfg[0] + iw, cfg[1] + ic, cfg[0], cfg[1], iw, ic, " ".join(cmd[1:]), comp[0], comp[1])
        log(
            f"  measured {' '.join(cmd[2:])}: {cfg[0]:.2f} s wall / {cfg[1]:.2f} s CPU; "
            f"+ imports of {', '.join(IMPORTS[key])}: {iw:.2f} s / {ic:.2f} s"
        )
    return out


_COMPOSE = """
import time, resource
from hydra import compose, initialize_config_dir
from lfd.config import CONF_DIR, register_configs
register_configs()
with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
    compose(config_name="config", overrides=["study=rope_tighten", "task=rope"])
    t, c = time.perf_counter(), time.process_time()
    for s in range(5):
        compose(config_name="config", overrides=["study=rope_tighten", "task=rope", f"seed={s}", "method=kinematic"])
    print((time.perf_counter() - t) / 5, (time.process_time() - c) / 5)
"""


def measure_compose(python: str = sys.executable, cwd: Path = REPO) -> tuple[float, float]:
    """Wall and CPU s of one more config composition in a running process (what each further
    cell of a ``python -m lfd batch`` job pays), the mean of 5 after a first one."""
    p = subprocess.run([python, "-c", _COMPOSE], cwd=cwd, capture_output=True, text=True)
    if p.returncode != 0:
        raise ProfileError(f"compose measurement failed:\n{p.stderr[-2000:]}")
    w, c = p.stdout.split()[-2:]
    return float(w), float(c)


# ----------------------------------------------------------------------------- summarising


@dataclass
class Row:
    label: tuple[str, ...]
    n: int
    wall_s: float
    cpu_s: float
    n_cpu_na: int
    overhead_wall_s: float
    overhead_cpu_s: float

    @property
    def share_cpu(self) -> float:
        return self.overhead_cpu_s / self.cpu_s if self.cpu_s > 0 else math.nan

    @property
    def share_wall(self) -> float:
        return self.overhead_wall_s / self.wall_s if self.wall_s > 0 else math.nan


def _overhead_of(job: Job, overhead: dict[tuple[str, str], Overhead] | Overhead) -> Overhead:
    """A job's fixed overhead: start-up, imports and one config; a batch job's further cells
    (``n_cells`` > 1) each add one config composition."""
    o = overhead if isinstance(overhead, Overhead) else overhead.get(job.key, Overhead(math.nan, math.nan))
    extra = max(0, job.n_cells - 1)
    if not extra:
        return o
    return Overhead(o.wall_s + extra * o.compose_wall_s, o.cpu_s + extra * o.compose_cpu_s, command=o.command)


def summarize(jobs: list[Job], overhead, by: tuple[str, ...]) -> list[Row]:
    """Rows grouped by the Job attributes ``by`` (e.g. ``("study", "stage")``)."""
    groups: dict[tuple, list[Job]] = {}
    for j in jobs:
        groups.setdefault(tuple(getattr(j, a) for a in by), []).append(j)

    def order(k):
        return tuple(STAGE_ORDER.index(v) if a == "stage" and v in STAGE_ORDER else v for a, v in zip(by, k))

    rows = []
    for k in sorted(groups, key=lambda k: tuple(str(x) for x in order(k))):
        rows.append(_row(k, groups[k], overhead))
    return rows


def _row(label, js: list[Job], overhead) -> Row:
    cpu_known = [j for j in js if not math.isnan(j.cpu_s)]
    ow = sum(_overhead_of(j, overhead).wall_s for j in js)
    # CPU share: only over the jobs whose CPU time Snakemake measured
    oc = sum(_overhead_of(j, overhead).cpu_s for j in cpu_known)
    return Row(
        tuple(label),
        len(js),
        sum(j.wall_s for j in js),
        sum(j.cpu_s for j in cpu_known),
        len(js) - len(cpu_known),
        ow,
        oc,
    )


def critical_path(jobs: list[Job], cores: int) -> dict:
    """Lower bound of the wall time on ``cores`` cores (see the module docstring's approximation)."""

    def longest(pred) -> tuple[float, str | None]:
        js = [j for j in jobs if pred(j)]
        if not js:
            return 0.0, None
        j = max(js, key=lambda j: j.wall_s)
        return j.wall_s, j.path

    chains = {}
    for study in sorted({j.study for j in jobs if not j.study.startswith("shared:") and j.study != "workflow"}):
        sj = [j for j in jobs if j.study == study]
        task, family = sj[0].task, sj[0].family
        if family == "deformable":
            steps = [
                ("synth", lambda j: j.study == f"shared:{task}" and j.stage == "synth"),
                ("warp", lambda j: j.study == f"shared:{task}" and j.stage == "warp"),
                ("execute", lambda j: j.study == study and j.stage == "execute"),
            ]
        elif family == "sculpt":
            steps = [
                ("synth", lambda j: j.study == "shared:sculpt" and j.stage == "synth"),
                ("align", lambda j: j.study == "shared:sculpt" and j.stage == "align"),
            ]
            if study != "sculpt_table1":
                steps.append(("fit", lambda j: j.study == "shared:sculpt" and j.stage == "fit"))
            steps.append(("cell", lambda j: j.study == study and j.stage in ("table1", "generalize")))
        else:
            steps = [("cell", lambda j: j.study == study and j.stage != "aggregate")]
        steps.append(("aggregate", lambda j: j.study == study and j.stage == "aggregate"))
        parts = [(name, *longest(p)) for name, p in steps]
        chains[study] = {"total_s": sum(p[1] for p in parts), "parts": parts}
    report_s, _ = longest(lambda j: j.stage == "report")
    total_cpu = sum(j.cpu_s for j in jobs if not math.isnan(j.cpu_s))
    total_wall = sum(j.wall_s for j in jobs)
    longest_study = max(chains, key=lambda s: chains[s]["total_s"]) if chains else None
    chain_s = (chains[longest_study]["total_s"] if longest_study else 0.0) + report_s
    return {
        "cores": cores,
        "cpu_bound_s": total_cpu / cores,
        "wall_sum_per_core_s": total_wall / cores,
        "chain_s": chain_s,
        "chain_study": longest_study,
        "report_s": report_s,
        "chains": chains,
        "bound_s": max(total_cpu / cores, chain_s),
    }


# ----------------------------------------------------------------------------- output


def _hms(s: float) -> str:
    if math.isnan(s):
        return "NA"
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def _pct(x: float) -> str:
    return "NA" if math.isnan(x) else f"{100 * x:.1f} %"


def table(header: list[str], rows: list[list[str]], right: set[int] | None = None) -> str:
    """An aligned markdown pipe table."""
    right = set(range(1, len(header))) if right is None else right
    w = [max(len(str(x)) for x in col) for col in zip(header, *rows)]

    def line(cells):
        return (
            "| "
            + " | ".join(str(c).rjust(w[i]) if i in right else str(c).ljust(w[i]) for i, c in enumerate(cells))
            + " |"
        )

    sep = "|" + "|".join(("-" * (w[i] + 1) + ":") if i in right else ("-" * (w[i] + 2)) for i in range(len(w))) + "|"
    return "\n".join([line(header), sep, *(line(r) for r in rows)])


def _cells(r: Row) -> list[str]:
    cpu = f"{r.cpu_s:.1f}" + (f" ({r.n_cpu_na} NA)" if r.n_cpu_na else "")
    return [
        str(r.n),
        f"{r.wall_s:.1f}",
        cpu,
        f"{r.cpu_s / r.wall_s:.2f}" if r.wall_s > 0 else "NA",
        f"{r.overhead_cpu_s:.1f}",
        _pct(r.share_cpu),
        _pct(r.share_wall),
    ]


COLS = ["jobs", "wall s", "CPU s", "CPU/wall", "overhead CPU s", "overhead/CPU", "overhead/wall"]


def render(jobs: list[Job], overhead, cp: dict, results: Path, measured: bool) -> str:
    out = []
    t0 = datetime.fromtimestamp(min(j.mtime for j in jobs)).strftime("%Y-%m-%d %H:%M")
    t1 = datetime.fromtimestamp(max(j.mtime for j in jobs)).strftime("%Y-%m-%d %H:%M")
    out.append(f"# Profile of the reproduction: {results}/benchmarks\n")
    out.append(
        f"{len(jobs)} benchmark files, written {t0} .. {t1} (a directory that holds several runs "
        f"mixes their times). Times are Snakemake's `s` (wall) and `cpu_time` per job; "
        f"`shared:<task>` are the demos, warps, alignments and policies that a task's studies share.\n"
    )
    out.append("## Per-job overhead\n")
    if isinstance(overhead, Overhead):
        out.append(
            f"Not measured (--no-measure): assumed {overhead.wall_s:g} s wall and {overhead.cpu_s:g} s CPU per job.\n"
        )
    else:
        rows = [
            [
                f"{k[0]} ({k[1]})",
                "python " + o.command,
                f"{o.cfg_wall_s:.2f} / {o.cfg_cpu_s:.2f}",
                f"{o.import_wall_s:.2f} / {o.import_cpu_s:.2f}",
                f"{o.wall_s:.2f} / {o.cpu_s:.2f}",
            ]
            for k, o in overhead.items()
        ]
        out.append(
            "Measured now (median of repeated runs; wall / CPU s): `--cfg job` = interpreter, Hydra, config "
            "composition without work; imports = the command's stage modules beyond lfd.cli + hydra. "
            "MLflow logging and file I/O count as work.\n"
        )
        out.append(table(["stage", "command", "--cfg job", "+ imports", "overhead/job"], rows, right={2, 3, 4}) + "\n")
    out.append("## Per study and stage\n")
    out.append(
        table(
            ["study", "stage", *COLS],
            [[*r.label, *_cells(r)] for r in summarize(jobs, overhead, ("study", "stage"))],
            right=set(range(2, 2 + len(COLS))),
        )
        + "\n"
    )
    out.append("## Per study\n")
    out.append(table(["study", *COLS], [[*r.label, *_cells(r)] for r in summarize(jobs, overhead, ("study",))]) + "\n")
    out.append("## Per stage\n")
    out.append(table(["stage", *COLS], [[*r.label, *_cells(r)] for r in summarize(jobs, overhead, ("stage",))]) + "\n")
    out.append(f"## Critical path on {cp['cores']} cores\n")
    out.append(
        "Approximation: per study, the longest job of each stage of its chain (deformable: synth -> warp -> "
        "execute -> aggregate; sculpting: synth -> align -> [fit ->] cell -> aggregate), then + report. "
        "Each stage's longest job may come from a different seed or scene, so the chain is slightly over-estimated.\n"
    )
    rows = []
    for s, c in sorted(cp["chains"].items(), key=lambda kv: -kv[1]["total_s"]):
        rows.append(
            [
                s,
                " -> ".join(f"{n} {w:.0f}" if path else f"{n} (none)" for n, w, path in c["parts"]),
                f"{c['total_s']:.1f}",
            ]
        )
    out.append(table(["study", "chain (longest job per stage, s)", "chain s"], rows, right={2}) + "\n")
    out.append(f"- total CPU / {cp['cores']} cores: {cp['cpu_bound_s']:.0f} s ({_hms(cp['cpu_bound_s'])})")
    out.append(
        f"- longest chain: {cp['chain_s']:.0f} s ({_hms(cp['chain_s'])}; {cp['chain_study']}"
        + (f" + report {cp['report_s']:.0f} s" if cp["report_s"] else "")
        + ")"
    )
    out.append(f"- lower bound of the wall time = max of the two: {cp['bound_s']:.0f} s ({_hms(cp['bound_s'])})")
    out.append(
        f"- for reference, sum of job wall times / {cp['cores']} cores: {cp['wall_sum_per_core_s']:.0f} s "
        f"({_hms(cp['wall_sum_per_core_s'])}); Snakemake's DAG build and scheduling come on top\n"
    )
    tot = _row(("total",), jobs, overhead)
    out.append("## Totals\n")
    out.append(f"- jobs: {tot.n}" + (f" ({tot.n_cpu_na} without a CPU time)" if tot.n_cpu_na else ""))
    out.append(f"- wall time, sum over jobs: {tot.wall_s:.0f} s ({_hms(tot.wall_s)})")
    out.append(f"- CPU time, sum over jobs: {tot.cpu_s:.0f} s ({_hms(tot.cpu_s)})")
    how = "measured" if measured else "assumed"
    out.append(
        f"- fixed per-job overhead ({how}): {tot.overhead_cpu_s:.0f} s CPU = {_pct(tot.share_cpu)} of CPU time; "
        f"{tot.overhead_wall_s:.0f} s wall = {_pct(tot.share_wall)} of wall time"
    )
    return "\n".join(out) + "\n"


_ELAPSED = re.compile(r"^Elapsed time: (?:(\d+) days?, )?(\d+):(\d\d):(\d\d(?:\.\d+)?)", re.M)


def snakemake_elapsed(log: Path) -> float | None:
    """Snakemake's ``Elapsed time`` of one run log (s), or None if the run did not finish."""
    m = _ELAPSED.findall(Path(log).read_text(errors="replace"))
    if not m:
        return None
    d, h, mi, sec = m[-1]
    return int(d or 0) * 86400 + int(h) * 3600 + int(mi) * 60 + float(sec)


_OWN_CPU = re.compile(r"lfd: Snakemake's own process used ([0-9.]+) s of CPU")


def snakemake_own_cpu(log: Path) -> float | None:
    """CPU s of Snakemake's own process (the scheduler, not its jobs), logged by the Snakefile's onsuccess."""
    m = _OWN_CPU.findall(Path(log).read_text(errors="replace"))
    return float(m[-1]) if m else None


def latest_run_log(results: Path) -> Path | None:
    """The newest finished Snakemake log of the workflow that wrote ``results`` (``../.snakemake/log``)."""
    logs = sorted(
        (Path(results).resolve().parent / ".snakemake" / "log").glob("*.snakemake.log"),
        key=lambda p: p.stat().st_mtime,
        reverse=True,
    )
    return next((p for p in logs if snakemake_elapsed(p) is not None), None)


def _as_workflow(j: Job) -> Job:
    from dataclasses import replace

    return replace(j, task="workflow")


def summary(
    jobs: list[Job],
    overhead,
    cp: dict,
    elapsed_s: float | None,
    log: Path | None,
    scheduler_cpu_s: float | None = None,
    sharing: Sharing | None = None,
) -> str:
    """A short markdown summary for the README: the run's Elapsed time, CPU, overhead, per study."""
    tot = _row(("total",), jobs, overhead)
    out = ["| the run | |", "| --- | --- |"]
    if elapsed_s is not None:
        out.append(f"| Snakemake's `Elapsed time` | {_hms(elapsed_s)} ({log.name if log else 'log'}) |")
    out += [
        f"| jobs | {tot.n} |",
        f"| CPU time, summed over jobs | {_hms(tot.cpu_s)} |",
        f"| fixed per-job overhead | {_pct(tot.share_cpu)} of the CPU time |",
        f"| lower bound on {cp['cores']} cores (CPU / cores, longest chain) | {_hms(cp['bound_s'])} |",
    ]
    if scheduler_cpu_s is not None:
        out.append(f"| CPU time of Snakemake's own process (the scheduler) | {_hms(scheduler_cpu_s)} |")
    if sharing is not None:
        out.append(
            f"| CPU time saved by computing {sharing.cells} shared cells once ({sharing.copies} study copies) "
            f"| {_hms(sharing.saved_cpu_s)} |"
        )
    out.append("")
    rows = [
        [str(r.label[0] or "workflow"), str(r.n), f"{r.cpu_s / 60:.1f}", _pct(r.share_cpu)]
        for r in summarize([j if j.task else _as_workflow(j) for j in jobs], overhead, ("task",))
    ]
    out.append(table(["task (its demos, warps, policies and every study of it)", "jobs", "CPU min", "overhead"], rows))
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="results", help="results directory holding benchmarks/ (default: results)")
    ap.add_argument("--out", help="also write the profile (markdown) to this file")
    ap.add_argument(
        "--summary-out", help="also write a short summary (markdown; the README's run-time table) to this file"
    )
    ap.add_argument(
        "--snakemake-log",
        help="Snakemake log of the run, for its Elapsed time (default: the newest "
        "finished one in ../.snakemake/log next to --results)",
    )
    ap.add_argument("--cores", type=int, default=2, help="cores for the critical-path bound (default: 2)")
    ap.add_argument(
        "--repeats", type=int, default=3, help="runs per overhead measurement; the median counts (default: 3)"
    )
    ap.add_argument("--no-measure", action="store_true", help="do not measure the overhead; assume --overhead-s")
    ap.add_argument(
        "--overhead-s", type=float, default=None, help="assumed per-job overhead, s (wall and CPU), with --no-measure"
    )
    ap.add_argument(
        "--compose-s",
        type=float,
        default=0.5,
        help="assumed cost of each further cell of a batch job (one config composition), s, with --no-measure",
    )
    args = ap.parse_args(argv)
    if args.cores < 1 or args.repeats < 1:
        ap.error("--cores and --repeats must be >= 1")
    if args.no_measure and args.overhead_s is None:
        ap.error("--no-measure needs --overhead-s X")
    results = Path(args.results)
    try:
        jobs = collect(results)
        if args.no_measure:
            overhead = Overhead(
                args.overhead_s, args.overhead_s, compose_wall_s=args.compose_s, compose_cpu_s=args.compose_s
            )
        else:
            print(f"measuring the per-job overhead ({args.repeats} runs each, {sys.executable}) ...", file=sys.stderr)
            overhead = measure_overhead(jobs, args.repeats, log=lambda m: print(m, file=sys.stderr))
    except ProfileError as exc:
        print(f"profile_reproduction: error: {exc}", file=sys.stderr)
        return 1
    cp = critical_path(jobs, args.cores)
    text = render(jobs, overhead, cp, results, measured=not args.no_measure)
    log = Path(args.snakemake_log) if args.snakemake_log else latest_run_log(results)
    elapsed = snakemake_elapsed(log) if log is not None and log.is_file() else None
    own = snakemake_own_cpu(log) if log is not None and log.is_file() else None
    if elapsed is not None:
        text += f"- Snakemake's Elapsed time of the run ({log}): {elapsed:.0f} s ({_hms(elapsed)})\n"
    if own is not None:
        text += f"- CPU time of Snakemake's own process (the scheduler, beside the jobs): {own:.0f} s ({_hms(own)})\n"
    sharing = sharing_saved(results, jobs)
    if sharing is not None:
        text += _sharing_line(sharing)
    print(text, end="")
    for dest, body in (
        (args.out, text),
        (args.summary_out, summary(jobs, overhead, cp, elapsed, log, own, sharing) if args.summary_out else None),
    ):
        if dest:
            Path(dest).parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(dest).with_name(Path(dest).name + ".tmp")
            tmp.write_text(body)
            os.replace(tmp, dest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
