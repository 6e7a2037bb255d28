"""What the command modules share: exit codes and option checks."""

from __future__ import annotations

import math

from vddo.exceptions import ConfigError

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_NOT_CONVERGED, EXIT_INTERRUPTED = 0, 2, 3, 4, 130


def positive_option(a, name: str, flag: str) -> None:
    x = getattr(a, name, None)
    if x is not None and not (math.isfinite(x) and x > 0):
        raise ConfigError(f"{flag} must be a positive number, got {x!r}")
