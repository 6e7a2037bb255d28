"""The ``vddo`` command (:func:`main`) and ``vddo bench``.

Light on purpose: the console script imports this module first, and :func:`main` installs the
signal handling (:mod:`vddo.cli.signals`) before the command's heavy imports (NumPy, Pinocchio,
the compiled core, about 0.3–0.6 s), so a Ctrl-C, SIGTERM or SIGHUP at any moment after the
interpreter has started ends with one line on stderr and exit 130 / 143 / 129, never with a
traceback from inside an import.
"""

from __future__ import annotations


def main(argv: list[str] | None = None) -> int:
    """The ``vddo`` command (:func:`vddo.cli.commands.main`, exit codes there), entered with the
    signals handled: an interrupt while the command's modules still load ends as one during
    the command does."""
    import signal
    import sys

    from vddo.cli.signals import (  # the standard library only
        Terminated,
        install_signals,
        restore_signals,
        signals_raised,
        stopped,
    )

    old: dict = {}
    drawer = None
    try:  # a Ctrl-C while the handlers go in (SIGTERM's is, SIGHUP's not yet) is one line too
        old = install_signals()
        with signals_raised():  # a signal an extension's import turned into its own error
            drawer = _early_drawer(sys.argv[1:] if argv is None else argv)
            from vddo.cli.commands import main as command

            return command(argv, drawer=drawer)
    except KeyboardInterrupt:
        stopped("interrupted (nothing written)")
        return 130  # EXIT_INTERRUPTED of vddo.cli.common, which may not be imported yet
    except Terminated as e:
        stopped(f"stopped by {signal.Signals(e.signum).name} (nothing written)")
        return 128 + e.signum  # EXIT_SIGNAL_BASE + the signal's number
    finally:
        if drawer is not None:
            drawer.close()
        restore_signals(old)


def _early_drawer(args: list[str]):
    """The figures' drawing process of a ``vddo run`` that will draw them, forked before
    NumPy is even imported here (:class:`vddo.viz.drawer.Drawer`: it imports NumPy and
    matplotlib, 0.5 s, while this process imports Pinocchio and runs), else None. From the
    words alone: a command line argparse reads otherwise only loses the early start."""
    words = [w for w in args if not w.startswith("-")]
    if not words or words[0] != "run" or {"--no-figures", "-h", "--help"} & set(args):
        return None
    import os

    from vddo.viz.drawer import Drawer  # (the standard library only, until it is used)

    # NumPy's OpenBLAS threads spin for their work, 2^28 cycles, once started: 0.12 s of CPU
    # of this process' import of NumPy and Pinocchio, on the core the drawing process imports
    # matplotlib on. Here they wait asleep instead (unless the user chose): the same threads
    # and the same numbers, a wake-up of microseconds on a large product.
    os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")
    return Drawer()


__all__ = ["main"]
