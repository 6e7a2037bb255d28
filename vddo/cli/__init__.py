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

    from vddo.cli.signals import Terminated, install_signals, signals_raised, stopped  # stdlib

    old: dict = {}
    try:  # a Ctrl-C while the handlers go in (SIGTERM's is, SIGHUP's not yet) is one line too
        old = install_signals()
        with signals_raised():  # a signal an extension's import turned into its own error
            from vddo.cli.commands import main as command

            return command(argv)
    except KeyboardInterrupt:
        stopped("interrupted (nothing written)")
        return 130  # EXIT_INTERRUPTED of vddo.cli.common, which may not be imported yet
    except Terminated as e:
        stopped(f"stopped by {signal.Signals(e.signum).name} (nothing written)")
        return 128 + e.signum  # EXIT_SIGNAL_BASE + the signal's number
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


__all__ = ["main"]
