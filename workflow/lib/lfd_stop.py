"""Stopping Snakemake stops its running jobs: SIGINT, SIGTERM and SIGHUP.

What Snakemake 9 does by itself (``snakemake/scheduling/job_scheduler.py``,
``snakemake/executors/local.py``): on SIGINT its local executor's ``cancel()`` waits for the
running jobs, which are in Snakemake's own process group and get no signal (only a Ctrl-C typed
at a terminal reaches them); on SIGTERM it "will exit after finishing currently running jobs";
SIGHUP it does not handle (it dies, its jobs run on). Measured: after a ``kill -INT``, a
``table1`` job went on computing and logging to MLflow for 15 s.

:func:`install` (from the Snakefile) adds: on SIGINT, SIGTERM or SIGHUP while jobs run, every
descendant process of Snakemake (the job shells and the stages under them) gets SIGTERM, and
SIGKILL if still alive after :data:`GRACE_S`; a stage ends its MLflow run KILLED and exits in
well under a second (``lfd.jobcontrol``). Then Snakemake goes on as its own handling does (the
stopped jobs count as failed). Before the scheduler exists (Snakemake reads the workflow and
builds its DAG) the signal prints one line and exits with ``128 + signal number``.
"""

from __future__ import annotations

import os
import signal
import sys
import time

#: seconds a job has to end after SIGTERM before it gets SIGKILL
GRACE_S = 10.0


def _say(text: str) -> None:
    print(f"lfd: {text}", file=sys.stderr, flush=True)


def _running(p) -> bool:
    import psutil

    try:
        return p.status() != psutil.STATUS_ZOMBIE
    except psutil.Error:
        return False


def _wait_ended(procs, timeout_s: float) -> list:
    """Wait until every process has ended or ``timeout_s`` passed; those still running.

    It never reaps (``psutil.wait_procs`` would): Snakemake's job thread must reap its own shell,
    or it takes the job for one that exited 0 ("completed successfully, but some output files are
    missing")."""
    deadline = time.monotonic() + timeout_s
    alive = [p for p in procs if _running(p)]
    while alive and time.monotonic() < deadline:
        time.sleep(0.05)
        alive = [p for p in alive if _running(p)]
    return alive


def stop_jobs(signame: str, grace_s: float = GRACE_S) -> None:
    """SIGTERM every descendant of this process, then SIGKILL those alive after ``grace_s``."""
    import psutil

    procs = psutil.Process().children(recursive=True)  # the whole tree first: a stage outlives its shell
    if not procs:
        return
    _say(f"{signame}: stopping the {len(procs)} process(es) of the running jobs")
    for sig, wait_s in ((signal.SIGTERM, grace_s), (signal.SIGKILL, 5.0)):
        for p in procs:
            try:
                p.send_signal(sig)
            except psutil.Error:
                pass
        procs = _wait_ended(procs, wait_s)
        if not procs:
            return
        _say(f"{len(procs)} process(es) still running after {wait_s:.0f} s: SIGKILL")


def install(workflow) -> None:
    """Install the handlers in Snakemake's main process (call it from the Snakefile)."""
    from snakemake.scheduling.job_scheduler import JobScheduler

    graceful = getattr(JobScheduler, "_lfd_graceful", JobScheduler.exit_gracefully)

    def exit_gracefully(self, *args):  # the scheduler's own SIGTERM handler, once it exists
        stop_jobs("SIGTERM")
        graceful(self, *args)

    JobScheduler._lfd_graceful = graceful
    JobScheduler.exit_gracefully = exit_gracefully

    def before_scheduling(signum) -> None:
        _say(
            f"{signal.Signals(signum).name} while Snakemake read the workflow and built its DAG: "
            "stopped, no job had started"
        )
        # os._exit, not SystemExit: Snakemake evaluates input functions and resources under
        # `except BaseException` and the DAG takes the error for a rule that does not apply (a dry
        # run SIGINTed in its DAG build then ended with status 0). Remove this run's locks first.
        persistence = workflow.persistence
        if persistence is not None and getattr(persistence, "_lockfile", None):
            persistence.unlock()
        sys.stdout.flush()
        os._exit(128 + signum)

    main_pid = os.getpid()

    def on_signal(signum, frame):
        if os.getpid() != main_pid:  # a process forked from Snakemake's (a compose worker): die as by default
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        scheduler = workflow.scheduler
        if scheduler is None:
            before_scheduling(signum)
        stop_jobs(signal.Signals(signum).name)
        if signum == signal.SIGINT:
            raise KeyboardInterrupt  # Snakemake's own cancel: the stopped jobs failed
        graceful(scheduler)  # SIGTERM, SIGHUP: Snakemake's graceful exit, now that nothing runs

    try:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):  # SIGTERM until the scheduler sets its own
            signal.signal(sig, on_signal)
    except ValueError:  # the Snakefile runs outside the main thread (Snakemake's API in a thread)
        pass
