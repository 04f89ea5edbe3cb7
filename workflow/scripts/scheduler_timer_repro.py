"""Reproducer of Snakemake's per-job re-selection timers (docs/upstream/snakemake-scheduler-timers.md).

Runs N ``sleep`` jobs on C cores, once as Snakemake ships and once with lfd's fix
(workflow/lib/lfd_scheduler_fix.py), and prints the peak thread count and the CPU time of
Snakemake's own process (its children, the jobs, excluded)::

    python workflow/scripts/scheduler_timer_repro.py [--jobs 150] [--cores 2] [--sleep 1.5]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LIB = Path(__file__).resolve().parents[1] / "lib"


def run(n_jobs: int, cores: int, sleep: float, fix: bool) -> tuple[int, float, float]:
    """(peak threads, CPU s of the snakemake process, wall s)."""
    with tempfile.TemporaryDirectory() as tmp:
        head = (
            (
                f'import sys\nsys.path.insert(0, "{LIB}")\nimport lfd_scheduler_fix\n'
                "assert lfd_scheduler_fix.install_scheduler_fix()\n"
            )
            if fix
            else ""
        )
        Path(tmp, "Snakefile").write_text(
            head + f'rule all:\n    input: expand("out/{{i}}", i=range({n_jobs}))\n\n'
            f'rule one:\n    output: "out/{{i}}"\n    shell: "sleep {sleep}; touch {{output}}"\n'
        )
        t0 = time.monotonic()
        proc = subprocess.Popen(
            [sys.executable, "-m", "snakemake", f"-c{cores}", "-q", "all"],
            cwd=tmp,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        peak, cpu = 0, 0.0
        tick = 100.0  # os.sysconf("SC_CLK_TCK") on Linux
        while proc.poll() is None:
            try:
                peak = max(peak, len(list(Path(f"/proc/{proc.pid}/task").iterdir())))
                f = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
                cpu = (int(f[11]) + int(f[12])) / tick  # utime + stime of the process itself
            except (FileNotFoundError, ProcessLookupError, IndexError):
                break
            time.sleep(0.1)
        _, err = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(err[-2000:])
        return peak, cpu, time.monotonic() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=150)
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--sleep", type=float, default=1.5)
    a = ap.parse_args(argv)
    import snakemake

    print(
        f"snakemake {snakemake.__version__}, Python {sys.version.split()[0]}, {a.jobs} jobs of sleep {a.sleep} s "
        f"on {a.cores} cores"
    )
    print("| run | peak threads | CPU of snakemake's process (s) | wall (s) |\n| --- | --- | --- | --- |")
    for fix in (False, True):
        peak, cpu, wall = run(a.jobs, a.cores, a.sleep, fix)
        print(f"| {'with the fix' if fix else 'as shipped'} | {peak} | {cpu:.1f} | {wall:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
