"""One pending re-selection timer for Snakemake's job scheduler.

The bug (Snakemake 9, ``snakemake.scheduling.job_scheduler.JobScheduler``): whenever the job-rate
limiter is on, which it is by default (``--max-jobs-per-timespan 100/1s``), the scheduler loop
arms one more ``threading.Timer`` (``_schedule_reevalutation``, sic) at the end of every pass, and
a pass runs for each timer that fires *and* for each finished job (``_proceed`` releases the
loop's semaphore). So every finished job starts one more timer chain that re-arms itself every
second for as long as jobs wait for a core: after k finished jobs the scheduler re-selects k
times per second, each pass stat-ing the inputs of every ready job.

Measured (docs/upstream/snakemake-scheduler-timers.md has the reproducer): 150 ``sleep 1.5``
jobs on 2 cores peak at 152 threads and use 10.6 s of scheduler CPU; with this fix 6 threads and
3.8 s (Snakemake 9.27.2). In lfd's full reproduction (199 jobs) Snakemake's own process used 38 min of CPU, taken
from the jobs on 2 cores; with the fix 1:51, and the run took 1:16 h instead of 1:40 h.

The fix: one pending timer, at the earliest deadline asked for. Every pass re-evaluates
everything, and a pass that still needs a later look arms the next timer; a request for an
earlier wake-up (the rate limiter's 1 s while a 10 s queue-input wait is pending) replaces the
later timer, a later one leaves the earlier timer alone. The timer is a daemon thread, so it
cannot keep the process alive after the last job.

Upstream threads that look like this bug:

- snakemake/snakemake#3804, "Snakemake forkbombing itself after upgrading from 7.32.0 to 9.13.2"
  (open): a workflow of many short jobs dies starting threads.
- snakemake/snakemake#3744, "Do not release lock when job finished" (open pull request): "the
  main loop is being rerun by the scheduler before the specified wait time has elapsed" with the
  rate limiter on; it removes the release on a finished job. This fix leaves that release (a
  finished job frees resources, a pass is due) and removes the timer chains instead.
- snakemake/snakemake#2354 was named as possibly related; it is not among the threads we could
  read, so it is not checked.

Applied only to the Snakemake versions it was tested on (:data:`TESTED`); any other version
runs unpatched, with one log line saying so.
"""

from __future__ import annotations

import logging
import threading
import time

_log = logging.getLogger("lfd.workflow")

#: Snakemake releases (major, minor) this fix was tested on: 9.27.1 and 9.27.2.
TESTED = {(9, 27)}


def _schedule_one_reevaluation(self, delay):
    """Arm the scheduler's re-selection timer ``delay`` s from now, unless one that fires sooner
    is already pending (a later pending one is replaced)."""
    lock = self.__dict__.setdefault("_lfd_reeval_lock", threading.Lock())
    deadline = time.monotonic() + float(delay)
    with lock:
        pending = self.__dict__.get("_lfd_reeval_timer")
        if pending is not None:
            if self._lfd_reeval_deadline <= deadline:
                return
            pending.cancel()

        def fire(timer_box):
            with lock:
                if self.__dict__.get("_lfd_reeval_timer") is not timer_box[0]:
                    return  # replaced by an earlier one after it fired
                self._lfd_reeval_timer = None  # cleared first: the pass this wakes may arm the next one
            self._open_jobs.release()

        box = []
        timer = threading.Timer(delay, fire, args=(box,))
        box.append(timer)
        timer.daemon = True
        self._lfd_reeval_timer = timer
        self._lfd_reeval_deadline = deadline
        timer.start()


def _version(v: str) -> tuple[int, int]:
    parts = (v.split(".") + ["0", "0"])[:2]
    return tuple(int("".join(ch for ch in p if ch.isdigit()) or 0) for p in parts)


def install_scheduler_fix(version: str | None = None) -> bool:
    """Replace ``JobScheduler._schedule_reevalutation`` with :func:`_schedule_one_reevaluation`.

    Parameters
    ----------
    version : str, optional
        Snakemake's version (default: the installed one).

    Returns
    -------
    bool
        True when installed; False, with one log line, for a version outside :data:`TESTED` or a
        Snakemake without the method (it then runs unpatched).
    """
    if version is None:
        from snakemake import __version__ as version
    if _version(version) not in TESTED:
        _log.warning(
            "lfd: Snakemake %s is not one the scheduler timer fix was tested on (%s); running it unpatched",
            version,
            ", ".join(f"{a}.{b}.x" for a, b in sorted(TESTED)),
        )
        return False
    try:
        from snakemake.scheduling.job_scheduler import JobScheduler
    except ImportError:
        _log.warning("lfd: snakemake.scheduling.job_scheduler not found; scheduler timer fix not installed")
        return False
    if not hasattr(JobScheduler, "_schedule_reevalutation"):
        _log.warning("lfd: JobScheduler._schedule_reevalutation not found; scheduler timer fix not installed")
        return False
    JobScheduler._schedule_reevalutation = _schedule_one_reevaluation
    return True
