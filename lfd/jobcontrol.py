"""How a stage process stops, and how two processes on one output meet.

Stopping
    :func:`install_stop_handlers` makes SIGINT, SIGTERM and SIGHUP raise :class:`Stopped` (a
    ``KeyboardInterrupt``) in the main thread, so the stage unwinds: a temporary file being
    written is removed (:func:`lfd.data.atomic_path`), an open MLflow run ends ``KILLED``
    (:func:`lfd.tracking.cell_run`) and the process exits with ``128 + signal number``. Further
    signals while it unwinds are ignored (SIGKILL, which ``workflow/lib/lfd_stop.py`` sends after
    its grace period, still ends it). A signal that arrives inside :func:`deferred_stop` (the
    MLflow calls that open or end a run) is raised when that block ends, so no run is left
    RUNNING.

Output lock
    :func:`output_lock` holds an exclusive ``fcntl.flock`` on ``<parent>/.<name>.lock`` next to a
    stage's output while the stage runs. A second process on the same output does not wait: it
    raises :class:`OutputBusy`, whose one-line message names the holder. The lock file is removed
    on release (a process that opened it meanwhile sees that the path now names another file, or
    none, and retries), so finished results carry no lock files. ``flock`` is advisory (only lfd's
    stages take it); on NFS Linux emulates it with byte-range locks, which the server arbitrates.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import signal
import socket
import time
from pathlib import Path
from typing import Iterator

__all__ = [
    "Stopped",
    "OutputBusy",
    "STOP_SIGNALS",
    "install_stop_handlers",
    "restore_handlers",
    "deferred_stop",
    "output_lock",
]

#: the signals that stop a stage cleanly
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Stopped(KeyboardInterrupt):
    """The process got a stop signal (``signum``: SIGINT, SIGTERM or SIGHUP)."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(self.signame)

    @property
    def signame(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        """``128 + signal number``, the shell's status of a process ended by that signal."""
        return 128 + self.signum


class OutputBusy(RuntimeError):
    """Another process holds the lock of the output this stage would write."""


# signal handlers run in the main thread between bytecodes: plain dict updates are enough
_state = {"stopping": None, "defer": 0, "pending": None}


def _on_signal(signum, frame) -> None:
    if _state["stopping"] is not None:  # already unwinding
        return
    if _state["defer"]:
        _state["pending"] = signum
        return
    _state["stopping"] = signum
    raise Stopped(signum)


def install_stop_handlers() -> dict:
    """Make :data:`STOP_SIGNALS` raise :class:`Stopped`; call it from the main thread.

    Returns
    -------
    dict
        The handlers it replaced, for :func:`restore_handlers`.
    """
    _state.update(stopping=None, defer=0, pending=None)
    return {sig: signal.signal(sig, _on_signal) for sig in STOP_SIGNALS}


def restore_handlers(previous: dict) -> None:
    """Put back the signal handlers :func:`install_stop_handlers` replaced."""
    for sig, handler in previous.items():
        signal.signal(sig, signal.SIG_DFL if handler is None else handler)


@contextlib.contextmanager
def deferred_stop() -> Iterator[None]:
    """Hold a stop signal until the block ends (keep it to a few short calls)."""
    _state["defer"] += 1
    try:
        yield
    finally:
        _state["defer"] -= 1
        signum = _state["pending"]
        if not _state["defer"] and signum is not None:
            _state["pending"] = None
            if _state["stopping"] is None:
                _state["stopping"] = signum
                raise Stopped(signum)


@contextlib.contextmanager
def output_lock(target: str | os.PathLike, what: str) -> Iterator[Path]:
    """Hold the exclusive lock of the output ``target`` (a directory or a file) for the block.

    Parameters
    ----------
    target : path
        What the stage writes (its cell directory, demos directory or output file). The lock file
        is ``<target's parent>/.<target's name>.lock``.
    what : str
        What the process does, for the refusal of a second one (``"table1"``).

    Raises
    ------
    OutputBusy
        Another process holds it; the message names that process and the output.
    """
    from .data import file_mode

    target = Path(target)
    lock = target.parent / f".{target.name}.lock"
    lock.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, file_mode())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip() or "another process"
            os.close(fd)
            raise OutputBusy(
                f"{target} is being written by {holder}; let that process finish (or stop it) and run again"
            ) from None
        try:
            if os.stat(lock).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)  # its holder removed it after we opened it: lock the file now at the path
    try:
        holder = f"pid {os.getpid()} on {socket.gethostname()} ({what}, since {time.strftime('%Y-%m-%d %H:%M:%S')})"
        os.ftruncate(fd, 0)  # a SIGKILLed holder's line may still be there
        os.pwrite(fd, holder.encode(), 0)
        yield lock
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lock)  # while still holding it
        os.close(fd)
