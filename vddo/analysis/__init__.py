"""Analysis of a closed loop's limit cycle: period, convergence, Floquet multipliers."""

from vddo.analysis.analyze import analyze
from vddo.analysis.floquet import Floquet, floquet, monodromy, section

__all__ = ["Floquet", "analyze", "floquet", "monodromy", "section"]
