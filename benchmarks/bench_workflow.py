"""The "does it work" path of the workflow: its dry run and the ``ci`` profile (issue 29, item 3).

Run: ``.venv/bin/python benchmarks/bench_workflow.py [--ci] [--repeats N]``

In a fresh copy of the repository (the files a clone has: ``Snakefile``, ``conf/``, ``lfd/``,
``workflow/``, ``pyproject.toml``, ``profiles``; no ``results/``, no ``.snakemake/``), it times

* ``reference``: ``snakemake --version``, the start-up of Snakemake's command line (the part
  of every number below that the workflow cannot change);
* ``dry run, cold``: ``snakemake -n`` for the default target in the fresh copy, as a new user's
  first command (every Hydra config composed, in parallel worker processes; the targets ~10 s);
* ``dry run, warm``: the same again (the composed configs read from ``.snakemake/lfd-compose``);
* ``ci dry run``: ``snakemake -n --workflow-profile workflow/profiles/ci`` (budget=ci);
* with ``--ci``, ``ci run``: ``make ci-workflow``'s command end to end (30 jobs; the target is
  3 min of wall time on 2 idle cores), then its second dry run (``ci no-op``: nothing to do).

Each is a child process; its CPU is the user + system time of the process and all its
descendants (``resource.getrusage(RUSAGE_CHILDREN)`` around it: the compose workers and the
jobs are included), its wall time that of the machine it ran on. On a loaded machine the wall
times grow with the load and the CPU times stay, so compare the CPU column, and the ratios to
the reference measured in the same run. The dry runs are the fastest of ``--repeats`` (each
cold one in a copy of its own).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CLONE = ("Snakefile", "conf", "lfd", "workflow", "pyproject.toml")


def fresh_copy(dst: Path) -> Path:
    """The files of a clone, in ``dst`` (no results, no Snakemake state, no caches)."""
    ignore = shutil.ignore_patterns("__pycache__", ".snakemake", "*.egg-info", ".hypothesis")
    dst.mkdir(parents=True)
    for name in CLONE:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dst / name, ignore=ignore, symlinks=True)
        else:
            shutil.copy2(src, dst / name)
    os.symlink("workflow/profiles", dst / "profiles")
    return dst


def timed(cmd: list[str], cwd: Path) -> tuple[float, float, subprocess.CompletedProcess]:
    """CPU (user + system, s, with every descendant) and wall time (s) of one command."""
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["PYTHONPATH"] = str(cwd)  # the copy's lfd, for snakemake and for the jobs
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed in {cwd}:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return cpu, wall, r


def snakemake(*args: str) -> list[str]:
    return [sys.executable, "-m", "snakemake", *args]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ci", action="store_true", help="also run the ci profile end to end (minutes)")
    ap.add_argument("--repeats", type=int, default=1, help="repetitions of each dry run (the fastest counts)")
    args = ap.parse_args(argv)

    rows: list[tuple[str, float, float, str]] = []
    with tempfile.TemporaryDirectory(prefix="lfd-bench-") as tmp:
        tmp = Path(tmp)

        def best(name, cmd, make_cwd, note=""):
            runs = [timed(cmd, make_cwd(k)) for k in range(args.repeats)]
            cpu, wall, r = min(runs, key=lambda t: t[0])
            rows.append((name, cpu, wall, note))
            return r

        best("reference: snakemake --version", snakemake("--version"), lambda k: REPO)
        cold = [fresh_copy(tmp / f"cold{k}") for k in range(args.repeats)]
        r = best("dry run, cold (fresh clone)", snakemake("-n", "--quiet", "rules"), lambda k: cold[k])
        n_jobs = _total(r.stdout + r.stderr)
        rows[-1] = (*rows[-1][:3], f"{n_jobs} jobs")
        best("dry run, warm", snakemake("-n", "--quiet", "rules"), lambda k: cold[0])
        r = best(
            "ci dry run (cold for budget=ci)",
            snakemake("-n", "--quiet", "rules", "--workflow-profile", "workflow/profiles/ci"),
            lambda k: cold[k],
        )
        rows[-1] = (*rows[-1][:3], f"{_total(r.stdout + r.stderr)} jobs")
        if args.ci:
            ci = fresh_copy(tmp / "ci")
            best(
                "ci run (make ci-workflow)",
                snakemake("--workflow-profile", "workflow/profiles/ci"),
                lambda k: ci,
                note="end to end",
            )
            r = best(
                "ci no-op (second dry run)", snakemake("-n", "--workflow-profile", "workflow/profiles/ci"), lambda k: ci
            )
            if "Nothing to be done" not in r.stdout + r.stderr:
                sys.exit("the ci run left jobs to do:\n" + (r.stdout + r.stderr)[-3000:])

    ref = rows[0][1]
    print(
        f"lfd workflow benchmark (python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load average "
        f"{os.getloadavg()[0]:.1f} at the end)"
    )
    print(f"{'':40s} {'CPU s':>8s} {'x ref':>7s} {'wall s':>8s}  note")
    for name, cpu, wall, note in rows:
        print(f"{name:40s} {cpu:8.2f} {cpu / ref:7.1f} {wall:8.1f}  {note}")
    print("CPU: user + system time of the command and its descendants; wall times grow with the machine's load.")


def _total(out: str) -> int:
    """The job count of Snakemake's job stats (``total  N``)."""
    for ln in out.splitlines():
        parts = ln.split()
        if len(parts) == 2 and parts[0] == "total" and parts[1].isdigit():
            return int(parts[1])
    return -1


if __name__ == "__main__":
    main()
