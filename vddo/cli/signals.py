"""SIGTERM and SIGHUP handled as SIGINT is, and a stdout whose reader went away."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator


class Terminated(BaseException):
    """SIGTERM or SIGHUP, raised where Python next runs so that every ``with`` and ``finally``
    cleans up as for SIGINT (a staging folder, a half-written file, a cluster)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


received: list[int] = []
"""The signals whose handler ran since :func:`install_signals` (their exception was raised)."""


def _on_signal(signum, frame):
    received.append(signum)
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


def install_signals() -> dict:
    """SIGINT (KeyboardInterrupt), SIGTERM and SIGHUP (:class:`Terminated`) raised where
    Python next runs, each noted in :data:`received` (main thread only; returns what to
    restore)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    if signal.getsignal(signal.SIGINT) is not _on_signal:  # not nested in vddo.cli.main's
        received.clear()
    old = {}
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        old[sig] = signal.signal(sig, _on_signal)
    return old


def restore_signals(old: dict) -> None:
    """Put back the handlers :func:`install_signals` replaced; leaving the outermost, forget
    the signals noted (a later command in this process starts without them)."""
    for sig, h in old.items():
        signal.signal(sig, h)
    if old and signal.getsignal(signal.SIGINT) is not _on_signal:
        received.clear()


def raise_received() -> None:
    """Raise the first signal noted since :func:`install_signals` again, where its exception
    did not end the command: a library that imports an optional module inside ``try: ...
    except ImportError`` drops it (an extension's C initialisation turns it into an
    ImportError), as Python does for one raised inside a finaliser, and the command would go
    on to write its outputs. Called before anything is put in place; a no-op without one."""
    if received:
        s = received[0]
        raise KeyboardInterrupt if s == signal.SIGINT else Terminated(s)


def as_signal(e: BaseException) -> BaseException:
    """The exception to handle for ``e``: where a signal's handler ran, the signal's own
    (KeyboardInterrupt, :class:`Terminated`) — C code initialising an extension module
    (NumPy's, contourpy's) turns the exception raised inside it into an ImportError of its
    own; else ``e``."""
    if received and not isinstance(e, KeyboardInterrupt | Terminated):
        s = received[0]
        return KeyboardInterrupt() if s == signal.SIGINT else Terminated(s)
    return e


@contextlib.contextmanager
def signals_raised() -> Iterator[None]:
    """Inside, an exception raised after a signal is re-raised as the signal's own
    (:func:`as_signal`), chained to it."""
    try:
        yield
    except Exception as e:
        s = as_signal(e)
        if s is e:
            raise
        raise s from e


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
