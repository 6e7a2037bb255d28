"""What the command modules share: exit codes, option checks, writing a folder of figures."""

from __future__ import annotations

import math
from pathlib import Path

from vddo.exceptions import ConfigError

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_NOT_CONVERGED, EXIT_INTERRUPTED = 0, 2, 3, 4, 130
# killed by a signal: 128 + its number, as a shell reports it (SIGHUP 129, SIGTERM 143)
EXIT_SIGNAL_BASE = 128


def write_files(path, flag: str, make) -> list[Path]:
    """Files into the folder ``path`` (``--figures``, ``view --out``): prepared and given a
    manifest (:func:`vddo.outputs.prepare_files_dir`), ``make(folder)`` writes them and returns
    their paths, which are added to the manifest and printed. If ``make`` fails, the files it
    added are removed (a folder it created too) and the ones it replaced are recorded as vddo's,
    so the folder stays one vddo may write again."""
    from vddo.cli.signals import raise_received
    from vddo.outputs import MARKER, files_under, prepare_files_dir, record, remove_made

    folder, made = prepare_files_dir(path, flag, report=True)
    before = files_under(folder)
    try:
        paths = [Path(p) for p in make(folder)]
        raise_received()  # a signal something dropped meanwhile: the files go as on one raised
        record(folder, paths)
    except BaseException:
        for p in files_under(folder) - before:
            if p.name != MARKER:
                p.unlink(missing_ok=True)
        kept = [p for p in before if p.name != MARKER and p.is_file()]
        if kept:
            record(folder, kept)
        remove_made(folder, made)
        raise
    for p in paths:
        print(p)
    return paths


def positive_option(a, name: str, flag: str) -> None:
    x = getattr(a, name, None)
    if x is not None and not (math.isfinite(x) and x > 0):
        raise ConfigError(f"{flag} must be a positive number, got {x!r}")
