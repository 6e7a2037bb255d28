"""The ``vddo`` command (:func:`main`) and ``vddo bench``."""

from vddo.cli.main import main

__all__ = ["main"]
