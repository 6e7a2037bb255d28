"""Phase-space orbits ξ(θ̄, ω̄) = 0 in a normalised phase plane (Masuya's letter, Sec. IV).

θ̄ = α_θ(θ − θ_c), ω̄ = α_ω(ω − ω_c) (M9). ξ is dimensionless. Each orbit gives ξ and its
partial derivatives with respect to the *physical* θ [rad] and ω [rad/s]:
ξ_θ = α_θ ∂ξ/∂θ̄ [1/rad], ξ_ω = α_ω ∂ξ/∂ω̄ [s/rad]. All methods take numpy arrays (batches).

Orbits whose ξ depends on ω̄ only through ω̄² (``even_in_omega``) also give
∂ξ/∂(ω̄²) without dividing, so the VDDO law's common factor ω̄ cancels analytically (M12 → M14).
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from vddo.core import core as _core
from vddo.exceptions import ConfigError
from vddo.phase.formula import derivative, evaluate, parse_formula, simplify, tape
from vddo.phase.orbit_memo import remember, shape_key, shared_key

Phase = float | np.ndarray
"""A phase coordinate (θ, ω, θ̄ or ω̄, or ξ and its partials): one float or an array (a batch)."""


@dataclass(frozen=True)
class Normalisation:
    """θ̄ = α_θ(θ − θ_c), ω̄ = α_ω(ω − ω_c); α_θ [1/rad], α_ω [s/rad] > 0."""

    alpha_theta: float = 1.0
    alpha_omega: float = 0.2
    theta_c: float = 0.0
    omega_c: float = 0.0

    def __post_init__(self) -> None:
        for name in ("alpha_theta", "alpha_omega"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val > 0):
                raise ConfigError(f"{name} must be a positive number, got {val!r}")

    def theta_bar(self, theta: Phase) -> np.ndarray:
        return self.alpha_theta * (np.asarray(theta) - self.theta_c)

    def omega_bar(self, omega: Phase) -> np.ndarray:
        return self.alpha_omega * (np.asarray(omega) - self.omega_c)

    def theta(self, theta_bar: Phase) -> np.ndarray:
        return np.asarray(theta_bar) / self.alpha_theta + self.theta_c

    def omega(self, omega_bar: Phase) -> np.ndarray:
        return np.asarray(omega_bar) / self.alpha_omega + self.omega_c


INT_POWER_MAX = 64


def power(x: Phase, e: float) -> np.ndarray:
    """x^e; for a whole e in [0, INT_POWER_MAX] by binary powering (left-to-right products
    fixed below, so the core's ``int_power`` (``vddo/core/phase_law.hpp``, used by
    ``phase_batch``) reproduces it bit for bit; NumPy's own ``**`` differs from libm's pow
    in the last bit for ~5 % of arguments), else ``x ** e``."""
    if not (e == int(e) and 0 <= e <= INT_POWER_MAX):
        return np.asarray(x) ** e
    k, base, out = int(e), np.asarray(x, float), None
    while k:
        if k & 1:
            out = base if out is None else out * base
        k >>= 1
        if k:
            base = base * base
    return np.ones_like(base) if out is None else out


class Orbit(ABC):
    """A closed curve ξ(θ̄, ω̄) = 0 in the normalised phase plane."""

    even_in_omega: bool = False
    name: str = "orbit"

    def __init__(self, norm: Normalisation | None = None) -> None:
        self.norm = norm or Normalisation()

    # -- in normalised coordinates
    @abstractmethod
    def xi_bar(self, tb: Phase, wb: Phase) -> Phase:
        """ξ(θ̄, ω̄) (dimensionless)."""

    @abstractmethod
    def grad_bar(self, tb: Phase, wb: Phase) -> tuple[Phase, Phase]:
        """(∂ξ/∂θ̄, ∂ξ/∂ω̄)."""

    def dxi_domega_sq(self, tb: Phase, wb: Phase) -> Phase:
        """∂ξ/∂(ω̄²) for orbits even in ω̄ (so ∂ξ/∂ω̄ = 2ω̄ · this)."""
        raise NotImplementedError(f"{self.name} is not even in ω̄")

    # -- in physical coordinates
    def xi(self, theta: Phase, omega: Phase) -> Phase:
        n = self.norm
        return self.xi_bar(n.theta_bar(theta), n.omega_bar(omega))

    def partials(self, theta: Phase, omega: Phase) -> tuple[Phase, Phase, Phase]:
        """(ξ, ξ_θ [1/rad], ξ_ω [s/rad]) at physical (θ, ω)."""
        n = self.norm
        tb, wb = n.theta_bar(theta), n.omega_bar(omega)
        gt, gw = self.grad_bar(tb, wb)
        return self.xi_bar(tb, wb), n.alpha_theta * gt, n.alpha_omega * gw

    def curve_bar(self, samples: int = 400) -> list[np.ndarray]:
        """Points (θ̄, ω̄) on ξ = 0 as a list of polylines (K×2 arrays), for plotting."""
        return _contour_polylines(self, samples)

    def extent_bar(self) -> float:
        return 2.0

    def core_spec(self) -> Any:
        """The orbit as the compiled core takes it (``_core.OrbitSpec``, ξ in ``PhaseLaw`` of
        ``vddo/core/phase_law.hpp``), or None (a formula orbit, a subclass): Python runs it."""
        return None

    def _spec(self, cls: Any, kind: str, **constants: Any) -> Any:
        if type(self) is not cls or _core is None or type(self.norm) is not Normalisation:
            return None
        n = self.norm
        return _core.OrbitSpec(
            kind=getattr(_core.OrbitKind, kind),
            alpha_theta=n.alpha_theta,
            alpha_omega=n.alpha_omega,
            theta_c=n.theta_c,
            omega_c=n.omega_c,
            **constants,
        )


class Ellipse(Orbit):
    """ξ = (θ̄/a)² + (ω̄/b)² − 1; a = b = 1 is the letter's unit circle (M11)."""

    even_in_omega = True
    name = "circle"

    def __init__(self, a: float = 1.0, b: float = 1.0, norm: Normalisation | None = None) -> None:
        super().__init__(norm)
        if not (a > 0 and b > 0):
            raise ConfigError(f"ellipse semi-axes must be > 0, got a={a!r}, b={b!r}")
        self.a, self.b = float(a), float(b)

    def xi_bar(self, tb: Phase, wb: Phase) -> Phase:
        return (tb / self.a) ** 2 + (wb / self.b) ** 2 - 1.0

    def grad_bar(self, tb: Phase, wb: Phase) -> tuple[Phase, Phase]:
        return 2.0 * tb / self.a**2, 2.0 * wb / self.b**2

    def dxi_domega_sq(self, tb: Phase, wb: Phase) -> Phase:
        return np.full_like(np.asarray(wb, float), 1.0 / self.b**2)

    def curve_bar(self, samples: int = 400) -> list[np.ndarray]:
        s = np.linspace(0, 2 * np.pi, samples)
        return [np.c_[self.a * np.cos(s), self.b * np.sin(s)]]

    def extent_bar(self) -> float:
        return max(self.a, self.b)

    def core_spec(self) -> Any:
        return self._spec(Ellipse, "ellipse", a=self.a, b=self.b)


class SuperEllipse(Orbit):
    """ξ = |θ̄|ⁿ + |ω̄|ⁿ − 1 (M15), n > 1 (the letter: n = 4)."""

    even_in_omega = True
    name = "superellipse"

    def __init__(self, n: float = 4.0, norm: Normalisation | None = None) -> None:
        super().__init__(norm)
        if not n > 1:
            raise ConfigError(f"super-ellipse exponent n must be > 1, got {n!r}")
        self.n = float(n)

    def xi_bar(self, tb: Phase, wb: Phase) -> Phase:
        return power(np.abs(tb), self.n) + power(np.abs(wb), self.n) - 1.0

    def grad_bar(self, tb: Phase, wb: Phase) -> tuple[Phase, Phase]:
        n = self.n
        return (
            n * power(np.abs(tb), n - 1) * np.sign(tb),
            n * power(np.abs(wb), n - 1) * np.sign(wb),
        )

    def dxi_domega_sq(self, tb: Phase, wb: Phase) -> Phase:
        # |ω̄|ⁿ = (ω̄²)^{n/2}
        return 0.5 * self.n * power(np.abs(wb), self.n - 2.0)

    def curve_bar(self, samples: int = 400) -> list[np.ndarray]:
        s = np.linspace(0, 2 * np.pi, samples)
        c, si = np.cos(s), np.sin(s)
        e = 2.0 / self.n
        return [np.c_[np.sign(c) * np.abs(c) ** e, np.sign(si) * np.abs(si) ** e]]

    def core_spec(self) -> Any:
        return self._spec(SuperEllipse, "super_ellipse", n=self.n)


class SpiricSection(Orbit):
    """ξ = (θ̄² + ω̄²)² − 2C₁θ̄² − 2C₂ω̄² + C₃ (M17); the letter: C₁ = 1.21, C₂ = C₃ = 1."""

    even_in_omega = True
    name = "spiric"

    def __init__(
        self,
        C1: float = 1.21,
        C2: float = 1.0,
        C3: float = 1.0,
        norm: Normalisation | None = None,
    ) -> None:
        super().__init__(norm)
        self.C1, self.C2, self.C3 = float(C1), float(C2), float(C3)

    def xi_bar(self, tb: Phase, wb: Phase) -> Phase:
        r2 = tb * tb + wb * wb
        return r2 * r2 - 2 * self.C1 * tb * tb - 2 * self.C2 * wb * wb + self.C3

    def grad_bar(self, tb: Phase, wb: Phase) -> tuple[Phase, Phase]:
        r2 = tb * tb + wb * wb
        return 4 * tb * (r2 - self.C1), 4 * wb * (r2 - self.C2)

    def dxi_domega_sq(self, tb: Phase, wb: Phase) -> Phase:
        return 2.0 * (tb * tb + wb * wb - self.C2)

    def extent_bar(self) -> float:
        return float(np.sqrt(2 * max(self.C1, self.C2))) * 1.05

    def core_spec(self) -> Any:
        return self._spec(SpiricSection, "spiric", C1=self.C1, C2=self.C2, C3=self.C3)


class FormulaOrbit(Orbit):
    """A user orbit from a formula string in ``theta_bar`` and ``omega_bar`` (aliases ``tb``,
    ``wb``, ``θ̄`` is not accepted). Derivatives are derived symbolically from the parsed tree;
    only numbers, the two variables, + − * / **, and the functions of :data:`FUNCTIONS` are
    accepted — nothing is ever evaluated as Python code.
    """

    name = "formula"

    def __init__(
        self, formula: str, norm: Normalisation | None = None, extent: float = 2.0
    ) -> None:
        super().__init__(norm)
        self.formula = formula
        self.expr = parse_formula(formula)
        self.d_t = simplify(derivative(self.expr, "tb"))
        self.d_w = simplify(derivative(self.expr, "wb"))
        self._extent = extent

    def xi_bar(self, tb: Phase, wb: Phase) -> Phase:
        return evaluate(self.expr, tb, wb)

    def grad_bar(self, tb: Phase, wb: Phase) -> tuple[Phase, Phase]:
        return evaluate(self.d_t, tb, wb), evaluate(self.d_w, tb, wb)

    def extent_bar(self) -> float:
        return self._extent

    def core_spec(self) -> Any:
        """ξ̄ and its two derivatives as postfix tapes (:func:`vddo.phase.formula.tape`),
        evaluated by ``Tape`` in ``vddo/core/tape.hpp``."""
        if _core is None:
            return None
        ops = {name: int(v) for name, v in _core.TapeOp.__members__.items()}
        tapes = [_core.TapeSpec(ops=c, values=v) for c, v in (tape(e, ops) for e in self._trees)]
        return self._spec(FormulaOrbit, "formula", xi=tapes[0], d_theta=tapes[1], d_omega=tapes[2])

    @property
    def _trees(self) -> tuple:
        return self.expr, self.d_t, self.d_w


ORBITS = {
    "circle": Ellipse,
    "ellipse": Ellipse,
    "superellipse": SuperEllipse,
    "spiric": SpiricSection,
    "formula": FormulaOrbit,
}


def closed_orbit_problem(orbit: Orbit, samples: int = 241, rays: int = 64) -> str | None:
    """:func:`_closed_orbit_problem`, once per process for the same orbit and normalisation
    (a sweep builds its scenario once per point, each time asking this of the same orbit;
    it is three quarters of that build)."""
    key = shared_key(orbit, "closed", samples, rays, dataclasses.astuple(orbit.norm))
    return remember(key, lambda: _closed_orbit_problem(orbit, samples, rays))


def _closed_orbit_problem(orbit: Orbit, samples: int, rays: int) -> str | None:
    """Why ξ̄ = 0 is not a usable orbit (None if it is), checked on samples of the square
    |θ̄|, |ω̄| ≤ L = 1.3·extent: ξ̄ is finite there; it keeps one sign on the square's edge (the
    zero set is bounded); every ray from the normalised origin meets the zero set before the
    edge (the curve goes around the origin; the spiric section's ring, whose inner and outer
    loops touch, passes); and ξ̄ changes sign along ω = 0 of the raw phase plane (θ̇ = ω turns
    back there, or the motion could not close)."""
    L = 1.3 * orbit.extent_bar()
    g = np.linspace(-L, L, samples)
    T, W = np.meshgrid(g, g)
    ang = (np.arange(rays) + 0.5) * (2 * np.pi / rays)  # off the axes, where pinch points sit
    r = np.linspace(0.0, L, 2001)
    RT, RW = np.outer(np.cos(ang), r), np.outer(np.sin(ang), r)
    wb0 = float(orbit.norm.omega_bar(0.0))
    with np.errstate(all="ignore"):
        Z = np.asarray(orbit.xi_bar(T, W), float) + np.zeros_like(T)
        ZR = np.asarray(orbit.xi_bar(RT, RW), float) + np.zeros_like(RT)
        Z0 = np.asarray(orbit.xi_bar(r * 0 + np.linspace(-L, L, r.size), r * 0 + wb0), float)
    bad = ~np.isfinite(Z)
    if bad.any() or not np.isfinite(ZR).all():
        i = np.argwhere(bad)[0] if bad.any() else None
        at = "" if i is None else f" at (θ̄, ω̄) = ({T[tuple(i)]:.3g}, {W[tuple(i)]:.3g})"
        return f"ξ is not finite{at} (within |θ̄|, |ω̄| ≤ {L:.3g})"
    edge = np.concatenate((Z[0], Z[-1], Z[:, 0], Z[:, -1]))
    if not (np.all(edge > 0) or np.all(edge < 0)):
        return (
            f"its zero set is not bounded within |θ̄|, |ω̄| ≤ {L:.3g} (ξ changes sign on that "
            "square's edge; for a formula, a larger 'extent' if the curve is bigger)"
        )
    s_out = np.sign(edge[0])
    if np.all(np.sign(Z) == s_out):
        return "ξ = 0 has no solution (ξ has one sign everywhere sampled)"
    s0 = np.sign(ZR[0, 0])
    if s0 == 0:
        return "the curve passes through the normalised origin (θ̄, ω̄) = (0, 0)"
    if not (np.sign(ZR) != s0).any(axis=1).all():
        return "the curve ξ = 0 does not go around the normalised origin (θ̄, ω̄) = (0, 0)"
    if not (np.sign(Z0) != np.sign(Z0[0])).any():
        return (
            f"the curve does not cross ω = 0 (ω̄ = {wb0:.3g}), so θ cannot turn back on it "
            "(check omega_c)"
        )
    return vertical_tangent_problem(orbit)


def vertical_tangent_problem(orbit: Orbit, samples: int = 801) -> str | None:
    """Why the VDDO family cannot follow ξ̄ = 0 (None if it can): the law solves a·u = −b with
    a = α_ω ∂ξ/∂ω̄ (M3), so at a regular point of the curve where ∂ξ/∂ω̄ = 0 the acceleration
    u is unbounded unless θ̇ = ω = 0 there (the curve's tangent is along ω̄: only a state at
    rest can move along it). Such points away from ω = 0 are a problem; singular points of the
    curve (∇ξ = 0, e.g. the spiric ring's pinch) are not: there b = 0 too, and the smoothed
    laws pass them."""
    wb0 = float(orbit.norm.omega_bar(0.0))
    tol_w = 1e-2 * orbit.extent_bar()
    with np.errstate(all="ignore"):
        for c in _contour_polylines(orbit, samples):
            gt, gw = (
                np.asarray(g, float) + 0.0 * c[:, 0] for g in orbit.grad_bar(c[:, 0], c[:, 1])
            )
            scale = float(np.nanmax(np.hypot(gt, gw))) or 1.0
            flip = np.nonzero(np.sign(gw[:-1]) * np.sign(gw[1:]) < 0)[0]
            for k in flip:
                f = gw[k] / (gw[k] - gw[k + 1])
                tb, wb = c[k] + f * (c[k + 1] - c[k])
                g_t = gt[k] + f * (gt[k + 1] - gt[k])
                if abs(wb - wb0) > tol_w and abs(g_t) > 0.05 * scale:  # not a pinch
                    return (
                        f"∂ξ/∂ω̄ vanishes on the curve at (θ̄, ω̄) = ({tb:.3g}, {wb:.3g}), away "
                        f"from ω = 0 (ω̄ = {wb0:.3g}): there the phase law's acceleration is "
                        "unbounded and no state can follow the orbit; make the curve's "
                        "θ-extremes lie on ω = 0 (e.g. a formula even in wb)"
                    )
    return None


def _contour_polylines(orbit: Orbit, samples: int) -> list[np.ndarray]:
    """ξ = 0 traced with matplotlib's contour generator on a grid (handles several loops).

    Kept per grid size and shape (the orbit's attributes but the normalisation, which the
    normalised curve does not depend on), for the process (:mod:`vddo.phase.orbit_memo`) or,
    where an attribute is not plain data, on the orbit: building a scenario asks for the same
    curve up to six times (checks, effort, plots), each a grid of up to 801² evaluations of ξ̄,
    and a sweep builds it once per point."""
    import contourpy

    def trace() -> list[np.ndarray]:
        L = orbit.extent_bar() * 1.3
        g = np.linspace(-L, L, samples)
        T, W = np.meshgrid(g, g)
        gen = contourpy.contour_generator(T, W, orbit.xi_bar(T, W))
        return [np.asarray(p) for p in gen.lines(0.0) if len(p) > 2]

    key = shared_key(orbit, "contour", samples)
    if key is not None:
        return [p.copy() for p in remember(key, trace)]
    cache = orbit.__dict__.setdefault("_contours", {})
    key = (samples, shape_key(orbit))
    if key not in cache:
        cache[key] = trace()
    return [p.copy() for p in cache[key]]
