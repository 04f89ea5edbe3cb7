"""workflow/lib/lfd_scheduler_fix.py: Snakemake's scheduler keeps one re-selection timer, not one per finished job."""

import importlib
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LIB = REPO / "workflow" / "lib"


def _load():
    if str(LIB) not in sys.path:
        sys.path.insert(0, str(LIB))
    return importlib.import_module("lfd_scheduler_fix")


class _FakeScheduler:
    def __init__(self):
        self._open_jobs = threading.Semaphore(0)


def test_importing_patches_nothing_and_untested_versions_stay_unpatched(caplog):
    from snakemake.scheduling.job_scheduler import JobScheduler

    before = JobScheduler._schedule_reevalutation
    fix = _load()
    assert JobScheduler._schedule_reevalutation is before
    with caplog.at_level("WARNING", logger="lfd.workflow"):
        assert not fix.install_scheduler_fix("9.28.0") and not fix.install_scheduler_fix("10.0.0")
    assert JobScheduler._schedule_reevalutation is before
    assert len(caplog.records) == 2 and "not one the scheduler timer fix was tested on" in caplog.text


def test_the_earliest_deadline_wins():
    """A pending 10 s wait (queue input) must not swallow the rate limiter's 1 s request, and a later
    request must not postpone an earlier pending one."""
    fix = _load()
    s = _FakeScheduler()
    fix._schedule_one_reevaluation(s, 10.0)
    t0 = time.monotonic()
    fix._schedule_one_reevaluation(s, 0.2)
    fix._schedule_one_reevaluation(s, 5.0)
    assert s._open_jobs.acquire(timeout=3.0)
    assert time.monotonic() - t0 < 2.0
    assert not s._open_jobs.acquire(timeout=0.5)  # the cancelled 10 s timer and the 5 s request: no second pass
    s._lfd_reeval_timer.cancel() if s._lfd_reeval_timer is not None else None


def test_many_requests_arm_one_timer_that_wakes_the_loop_once():
    fix = _load()
    s = _FakeScheduler()
    for _ in range(50):  # what 50 finished jobs did to Snakemake's loop
        fix._schedule_one_reevaluation(s, 0.2)
    assert s._lfd_reeval_timer.daemon  # cannot hold the process open after the last job
    assert s._open_jobs.acquire(timeout=2.0)  # the one timer wakes the loop
    assert not s._open_jobs.acquire(timeout=0.5)  # and only once: no 49 more passes
    # the fired timer is cleared before it wakes the loop, so the pass it starts can arm the next one
    fix._schedule_one_reevaluation(s, 0.05)
    assert s._open_jobs.acquire(timeout=2.0)


def test_it_patches_the_installed_snakemake():
    """Fails when a Snakemake upgrade renames the method: then check whether the bug is fixed upstream."""
    from snakemake.scheduling.job_scheduler import JobScheduler

    original = JobScheduler._schedule_reevalutation
    try:
        assert _load().install_scheduler_fix()
        assert JobScheduler._schedule_reevalutation.__name__ == "_schedule_one_reevaluation"
    finally:
        JobScheduler._schedule_reevalutation = original


@pytest.mark.parametrize("with_fix, max_threads", [(True, 12), pytest.param(False, None, marks=pytest.mark.slow)])
def test_a_real_snakemake_run_keeps_few_threads(tmp_path, with_fix, max_threads):
    """40 short jobs on 2 cores: with the fix the scheduler stays at a handful of threads.

    Without it every finished job leaves one more timer thread (an independent check that the bug
    this fix is for exists in the installed Snakemake; if that case fails, upstream fixed it).
    """
    snakefile = tmp_path / "Snakefile"
    head = (
        (
            f'import sys\nsys.path.insert(0, "{LIB}")\nimport lfd_scheduler_fix\n'
            "assert lfd_scheduler_fix.install_scheduler_fix()\n"
        )
        if with_fix
        else ""
    )
    snakefile.write_text(
        head + 'rule all:\n    input: expand("out/{i}", i=range(40))\n\n'
        'rule one:\n    output: "out/{i}"\n    shell: "sleep 0.3; touch {output}"\n'
    )
    proc = subprocess.Popen(
        [sys.executable, "-m", "snakemake", "-c2", "-q", "all"],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    peak = 0
    t0 = time.monotonic()
    while proc.poll() is None and time.monotonic() - t0 < 300:
        try:
            peak = max(peak, len(list(Path(f"/proc/{proc.pid}/task").iterdir())))
        except FileNotFoundError:
            break
        time.sleep(0.1)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err[-2000:]
    assert len(list((tmp_path / "out").iterdir())) == 40
    if with_fix:
        assert peak <= max_threads, f"{peak} threads"
    else:
        assert peak >= 25, (
            f"only {peak} threads: has Snakemake fixed its timer chains? then drop workflow/lib/lfd_scheduler_fix.py"
        )
