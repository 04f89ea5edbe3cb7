# One pending re-selection timer for Snakemake's job scheduler (plain Python, so tests can load it).
#
# Snakemake 9 (up to 9.27.1, the newest on PyPI) re-selects jobs after a timer whenever its job-rate
# limiter is on, which it is by default (--max-jobs-per-timespan 100/1s). Its scheduler loop arms one
# more timer (threading.Timer) at the end of every pass, and a pass runs for each timer that fires
# *and* for each finished job. So every finished job starts one more timer chain that re-arms itself
# every second for as long as jobs wait for a core: after k finished jobs the scheduler re-selects
# k times per second, each pass stat-ing the inputs of every ready job. In a full reproduction (199
# jobs, 100 min) its main process used 38 min of CPU, taken from the jobs on 2 cores (with this fix:
# 1:51 of CPU, and the run took 1:16 instead of 1:40); a toy workflow
# of 150 `sleep 1.5` jobs on 2 cores shows 152 threads and 9.7 s of scheduler CPU (3.1 s with this fix,
# 6 threads). One pending timer is enough: every pass re-evaluates everything, and a pass that still
# needs a later look arms the next timer. The timer is a daemon thread, so it cannot keep the process
# alive after the last job (non-daemon timers delay the exit by up to the limiter's timespan).
import logging
import threading

_log = logging.getLogger("lfd.workflow")


def _schedule_one_reevaluation(self, delay):
    """Arm the scheduler's re-selection timer unless one is already pending."""
    lock = self.__dict__.setdefault("_lfd_reeval_lock", threading.Lock())
    with lock:
        if self.__dict__.get("_lfd_reeval_timer") is not None:
            return

        def fire():
            with lock:
                self._lfd_reeval_timer = None  # cleared first: the pass this wakes may arm the next one
            self._open_jobs.release()

        timer = threading.Timer(delay, fire)
        timer.daemon = True
        self._lfd_reeval_timer = timer
        timer.start()


def install_scheduler_fix():
    """Replace ``JobScheduler._schedule_reevalutation`` (sic) with one that keeps a single timer.

    Returns True when installed; False (with a warning) when this Snakemake has no such method, so a
    Snakemake that renamed it still runs, only without the fix.
    """
    try:
        from snakemake.scheduling.job_scheduler import JobScheduler
    except ImportError:  # another layout: run unpatched
        _log.warning("lfd: snakemake.scheduling.job_scheduler not found; scheduler timer fix not installed")
        return False
    if not hasattr(JobScheduler, "_schedule_reevalutation"):
        _log.warning("lfd: JobScheduler._schedule_reevalutation not found; scheduler timer fix not installed")
        return False
    JobScheduler._schedule_reevalutation = _schedule_one_reevaluation
    return True


if "workflow" in globals():  # included by a Snakefile; a plain import (the tests) patches nothing
    install_scheduler_fix()
