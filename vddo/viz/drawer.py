"""A process that draws figures while the caller goes on: forked as soon as a command knows it
will draw, it imports matplotlib (about half a second, a quarter of a default ``vddo run``)
while the caller builds and runs its scenario, then draws what it is sent (arrays and strings,
:func:`vddo.viz.figure_data.figure_data`) while the caller writes its other outputs.

Where ``fork`` is not available (not Linux or macOS) the work is done in the caller's process
when its result is asked for: the same calls, the same files. The process ignores SIGINT (a
Ctrl-C reaches the whole process group: the caller decides) and is ended by the caller
(:meth:`Drawer.close`), which it does before it removes a folder the process may write into.
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import os
import pickle
import signal
import sys
import threading
from typing import Any

PRELOAD = ("vddo.viz.figures",)  # matplotlib (Agg) and vddo's figures
_SIGNALS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}


def _pickled(reply: tuple[str, Any]) -> bytes:
    """A job's reply ``("ok", value)`` or ``("error", exception)`` as bytes; an exception that
    does not pickle as a RuntimeError with its type and text."""
    try:
        return pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as e:  # an exception that does not pickle: its type and text
        err = RuntimeError(f"{type(reply[1]).__name__}: {reply[1]} ({e})")
        return pickle.dumps(("error", err), protocol=pickle.HIGHEST_PROTOCOL)


def _die_with(parent: int) -> None:
    """This process gets SIGKILL when its parent ``parent`` ends, however it ends (Linux's
    PR_SET_PDEATHSIG); and ends at once where that parent is already gone."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(1, int(signal.SIGKILL), 0, 0, 0) != 0:  # PR_SET_PDEATHSIG
        os._exit(1)
    if os.getppid() != parent:  # it went before the death signal was set
        os._exit(1)


class Forked:
    """``fn(*args)`` run in a process forked from this one while this one goes on;
    :meth:`result` waits for its value (or raises what it raised). Used by a drawing process,
    which has matplotlib imported, to draw its figures side by side (a fork costs milliseconds).

    The forked process dies with this one however this one ends (:func:`_die_with`); while one
    is under way a SIGTERM here ends it first and waits for it, then ends this process as
    SIGTERM does: nothing more is written once this process is gone (it holds this process'
    copies of a drawer's pipes only as long as this process lives). Where it is
    :meth:`available`."""

    @staticmethod
    def available() -> bool:
        """Linux, the main thread, and more than one core for this process (on one, a forked
        process would only take turns with this one, and cost its fork)."""
        if not sys.platform.startswith("linux") or len(os.sched_getaffinity(0)) < 2:
            return False
        return threading.current_thread() is threading.main_thread()

    def __init__(self, fn, *args):
        if not sys.platform.startswith("linux"):  # (the parent-death signal)
            raise RuntimeError("Forked: Linux only")
        if threading.current_thread() is not threading.main_thread():  # (signal handlers)
            raise RuntimeError("Forked: from the main thread only")
        r, w = os.pipe()
        parent = os.getpid()
        # no SIGTERM handler of this process may run in the forked one before it sets its own
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
        self.pid = os.fork()
        if self.pid == 0:  # the forked process: its reply, then out, never back to the caller
            code = 1
            try:
                os.close(r)
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
                signal.pthread_sigmask(signal.SIG_SETMASK, old)
                _die_with(parent)
                try:
                    reply: tuple[str, Any] = ("ok", fn(*args))
                except Exception as e:
                    reply = ("error", e)
                with os.fdopen(w, "wb") as f:
                    f.write(_pickled(reply))
                code = 0
            finally:
                os._exit(code)
        try:
            os.close(w)
            self._r: int | None = r
            if not _LIVE:
                _LIVE_OLD[:] = [signal.signal(signal.SIGTERM, _on_term)]
            _LIVE.append(self)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

    def _reap(self) -> int:
        if self._r is None:
            return 0
        os.close(self._r)
        self._r = None
        status = os.waitpid(self.pid, 0)[1]
        _LIVE.remove(self)
        if not _LIVE:
            signal.signal(signal.SIGTERM, _LIVE_OLD.pop())
        return status

    def kill(self) -> None:
        """End the forked process at once and wait for it."""
        if self._r is not None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:  # it has exited: only the wait is left
                pass
            self._reap()

    def result(self) -> Any:
        if self._r is None:
            raise RuntimeError("Forked.result: the process was ended or its result taken")
        chunks = []
        while chunk := os.read(self._r, 1 << 20):
            chunks.append(chunk)
        status = self._reap()
        if not chunks:
            raise RuntimeError(f"the forked drawing process ended (wait status {status})")
        tag, value = pickle.loads(b"".join(chunks))
        if tag == "error":
            raise value
        return value


_LIVE: list[Forked] = []  # the forked processes under way, and SIGTERM's handler before them
_LIVE_OLD: list = []


def _on_term(signum, frame) -> None:
    """SIGTERM while forked processes are under way: they end first, then this process, as
    SIGTERM ends it."""
    for f in list(_LIVE):
        f.kill()
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.kill(os.getpid(), signal.SIGTERM)


def _call(fn: str, args: tuple) -> Any:
    module, name = fn.split(":")
    return getattr(importlib.import_module(module), name)(*args)


def _serve(jobs, results, preload: tuple[str, ...], theirs: tuple) -> None:
    """The process: import ``preload``, then run each job ``(fn, args)`` received on ``jobs``
    and send ``("ok", value)`` or ``("error", exception)`` on ``results``, until None or the
    caller's end of ``jobs`` closes (``theirs``, the caller's ends, inherited by the fork, are
    closed first: else a caller killed outright would leave this process waiting forever)."""
    for c in theirs:
        c.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)  # blocked by the caller over the fork
    # NumPy's OpenBLAS on one thread here (unless the user chose): its worker threads' start
    # was 0.15 s of CPU of this process' import, taken from the caller on the other core, and
    # figures do no linear algebra worth a thread
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    failed: BaseException | None = None
    try:
        for m in preload:
            importlib.import_module(m)
    except Exception as e:  # said on the first job, as the caller's own import would
        failed = e
    while True:
        try:
            job = jobs.recv()
        except EOFError:  # the caller is gone
            return
        if job is None:
            return
        try:
            if failed is not None:
                raise failed
            reply: tuple[str, Any] = ("ok", _call(*job))
        except Exception as e:
            reply = ("error", e)
        results.send_bytes(_pickled(reply))


class Drawer:
    """One drawing process (see the module docstring); a context manager that ends it.

    ``submit(fn, *args)`` sends one job (``fn`` as ``"module:function"``), ``result()`` waits for
    its value (or raises what it raised); one job at a time."""

    def __init__(self, preload: tuple[str, ...] = PRELOAD, fork: bool = True):
        self._proc = None
        self._job: tuple[str, tuple] | None = None
        self._sender: threading.Thread | None = None
        if not fork or "fork" not in mp.get_all_start_methods():  # drawn in-process
            return
        ctx = mp.get_context("fork")
        jobs_r, self._jobs = ctx.Pipe(duplex=False)  # pipes, not sockets
        self._results, results_w = ctx.Pipe(duplex=False)
        # no signal handler of the caller's may run in the child before it sets its own
        old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
        try:
            self._proc = ctx.Process(
                target=_serve,
                args=(jobs_r, results_w, preload, (self._jobs, self._results)),
                daemon=True,
                name="vddo-drawer",
            )
            self._proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
            jobs_r.close()
            results_w.close()

    @classmethod
    def in_this_process(cls) -> Drawer:
        """A drawer that runs its jobs in this process, when their result is asked for."""
        return cls(fork=False)

    @property
    def in_process(self) -> bool:
        """True where the jobs run in the caller's process (no fork)."""
        return self._proc is None

    def submit(self, fn: str, *args) -> None:
        if self._job is not None:
            raise RuntimeError("Drawer.submit: the previous job's result was not taken")
        self._job = (fn, args)
        if self._proc is not None:
            # sent by a thread: the pipe holds 64 KiB, and until the process has imported
            # what it preloads nobody reads it (a run's figure data is a few MB)
            data = pickle.dumps(self._job, protocol=pickle.HIGHEST_PROTOCOL)
            self._sender = threading.Thread(
                target=self._send, args=(data,), name="vddo-drawer-send", daemon=True
            )
            self._sender.start()

    def _send(self, data: bytes) -> None:
        try:
            self._jobs.send_bytes(data)
        except OSError:  # the process is gone: result() says so
            pass

    def result(self) -> Any:
        if self._job is None:
            raise RuntimeError("Drawer.result: no job was submitted")
        job, self._job = self._job, None
        if self._proc is None:
            return _call(*job)
        if self._sender is not None:
            self._sender.join()
            self._sender = None
        try:
            tag, value = self._results.recv()
        except EOFError:
            self._proc.join(1.0)
            code = self._proc.exitcode
            raise RuntimeError(f"the drawing process ended (exit code {code})") from None
        if tag == "error":
            raise value
        return value

    def close(self) -> None:
        """End the process (at once: a job under way is abandoned) and wait for it."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.is_alive():
            proc.terminate()
        proc.join()
        if self._sender is not None:  # its write fails once the process is gone
            self._sender.join()
            self._sender = None
        self._jobs.close()
        self._results.close()

    def __enter__(self) -> Drawer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
