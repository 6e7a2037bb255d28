"""vddo's compiled core (``vddo/core/*.hpp, *.cpp``: C++ on Pinocchio's and Eigen's API, bound
with pybind11 in ``bindings.cpp``; the layout is in docs/architecture.md).

``core`` is the extension module, or None where it was not built or does not match the
Pinocchio it runs with; ``unavailable`` then says why in one line (the runs say it once and
take the Python path, which gives the same results to round-off). ``VDDO_CORE=0`` in the
environment turns the core off (the Python twin then runs everywhere).
"""

from __future__ import annotations

import os
from typing import Any

import pinocchio  # first: its libpinocchio_default is the one the core links to

core: Any = None
unavailable: str | None = None
if os.environ.get("VDDO_CORE", "1") == "0":
    unavailable = "the compiled core is off (VDDO_CORE=0); the Python path runs"
else:
    try:
        from vddo.core import _core as core
    except ImportError as e:  # pragma: no cover - depends on the install
        unavailable = f"the compiled core is not built ({e}); the Python path runs"
    else:
        if core.PINOCCHIO_VERSION != pinocchio.__version__:  # pragma: no cover
            unavailable = (
                f"the compiled core was built against Pinocchio {core.PINOCCHIO_VERSION}, this "
                f"is {pinocchio.__version__}: reinstall vddo; the Python path runs"
            )
            core = None
        elif not hasattr(core, "RunStatus"):  # pragma: no cover - a build of an older vddo
            unavailable = (
                "the compiled core is older than this vddo: reinstall vddo; the Python path runs"
            )
            core = None

__all__ = ["core", "unavailable"]
