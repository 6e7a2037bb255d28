"""SIGTERM and SIGHUP handled as SIGINT is, and a stdout whose reader went away."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading


class Terminated(BaseException):
    """SIGTERM or SIGHUP, raised where Python next runs so that every ``with`` and ``finally``
    cleans up as for SIGINT (a staging folder, a half-written file, a cluster)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _raise_terminated(signum, frame):
    raise Terminated(signum)


def install_signals() -> dict:
    """SIGTERM and SIGHUP handled like SIGINT (main thread only; returns what to restore)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    old = {}
    for sig in (signal.SIGTERM, signal.SIGHUP):
        old[sig] = signal.signal(sig, _raise_terminated)
    return old


def quiet_stdout() -> None:
    """The reader of stdout went away: further writes (and the interpreter's final flush)
    go to /dev/null instead of raising again."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def stopped(msg: str) -> None:
    """The one line of a run stopped by a signal, ``vddo: <msg>``, on a fresh line of stderr (a
    progress bar may hold the current one)."""
    with contextlib.suppress(OSError, ValueError):
        sys.stdout.flush()
    with contextlib.suppress(OSError, ValueError):
        print(f"vddo: {msg}", file=sys.stderr)
