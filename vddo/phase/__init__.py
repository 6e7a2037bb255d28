"""The phase-space layer: orbits ξ(θ̄, ω̄) = 0, the formula language, the ZDA smoother and the
VDDO-family laws (VDDO, VDDO-IR, ZDA-VDDO), the coupling of phase coordinates."""

from vddo.phase.coupling import PhaseCoupling
from vddo.phase.fourier import FitReport, FourierOrbit, data_normalisation, fit_fourier
from vddo.phase.laws import LAWS, VDDO, VDDOIR, ZDAVDDO, Gain, PhaseLaw
from vddo.phase.orbits import (
    ORBITS,
    Ellipse,
    FormulaOrbit,
    Normalisation,
    Orbit,
    SpiricSection,
    SuperEllipse,
    closed_orbit_problem,
)

__all__ = [
    "LAWS",
    "ORBITS",
    "VDDO",
    "VDDOIR",
    "ZDAVDDO",
    "Ellipse",
    "FitReport",
    "FormulaOrbit",
    "FourierOrbit",
    "Gain",
    "Normalisation",
    "Orbit",
    "PhaseCoupling",
    "PhaseLaw",
    "SpiricSection",
    "SuperEllipse",
    "closed_orbit_problem",
    "data_normalisation",
    "fit_fourier",
]
