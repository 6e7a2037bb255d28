"""What depends on an orbit's parameters alone, computed once per process: its zero set's
contour and its closedness check (:mod:`vddo.phase.orbits`), which a sweep would otherwise
redo for every point's build of the same scenario."""

from __future__ import annotations

import numpy as np

_SHARED: dict = {}
"""Results that depend on an orbit's parameters alone, for the process (at most
``_SHARED_MAX``, the oldest dropped first)."""
_SHARED_MAX = 256
_NOT_SHAPE = ("norm", "_contours", "fit")
"""An orbit's attributes ξ̄ does not depend on (the normalisation, caches, a fit's report)."""


def _plain(v) -> bool:
    """Plain data: its repr (or an array's bytes) is its value, never an object's address."""
    if v is None or isinstance(v, (bool, int, float, str)):
        return True
    if isinstance(v, np.ndarray):
        return v.dtype.kind in "biuf"
    if isinstance(v, (list, tuple)):
        return all(_plain(x) for x in v)
    return False


def shared_key(orbit, *what) -> tuple | None:
    """The process-wide key of ``what`` for this orbit, or None where an attribute is not plain
    data (a repr that names an address could match a later object's at the same address)."""
    if not all(_plain(v) for k, v in vars(orbit).items() if k not in _NOT_SHAPE):
        return None
    return (*what, shape_key(orbit))


def remember(key: tuple | None, compute):
    """``compute()``, kept in :data:`_SHARED` under ``key`` (not kept where key is None)."""
    if key is None:
        return compute()
    if key not in _SHARED:
        if len(_SHARED) >= _SHARED_MAX:
            _SHARED.pop(next(iter(_SHARED)), None)
        _SHARED[key] = compute()
    return _SHARED[key]


def shape_key(orbit) -> tuple:
    """What ξ̄ depends on: the orbit's class and attributes but ``norm`` (arrays by value)."""
    items = []
    for k, v in sorted(vars(orbit).items()):
        if k in _NOT_SHAPE:
            continue
        a = v if isinstance(v, np.ndarray) else None
        items.append((k, (a.dtype.str, a.shape, a.tobytes()) if a is not None else repr(v)))
    return (type(orbit).__qualname__, tuple(items))
