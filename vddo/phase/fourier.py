"""Orbits from data: a closed curve around its centre, fitted to samples of (θ, ω).

In the normalised plane (θ̄, ω̄) = ρ̄ (cos φ, sin φ) the curve is ρ̄ = r(φ) with
1/r(φ)² = g(φ), a trigonometric polynomial of order N,

    g(φ) = c₀ + Σ_{k=1..N} (a_k cos kφ + b_k sin kφ)          (g > 0 for every φ),

and the orbit function is homogeneous of degree 2 in ρ̄,

    ξ̄ = ρ̄² g(φ) − 1 = (ρ̄/r(φ))² − 1,
    ∂ξ̄/∂θ̄ = 2θ̄ g − ω̄ g′(φ),   ∂ξ̄/∂ω̄ = 2ω̄ g + θ̄ g′(φ)      (ρ̄² ∇φ = (−ω̄, θ̄)),

exact and free of division: ξ̄ is C¹ at the centre too (ξ̄ = −1, ∇ξ̄ = 0 there), its radial
derivative 2ρ̄g never vanishes away from it (the curve is regular), and with g ≡ 1 it is the
letter's unit circle θ̄² + ω̄² − 1 (M11); an ellipse about the centre has g of order 2 exactly.

The fit (:func:`fit_fourier`) is linear least squares of ξ̄ itself at the samples (the rows
ρ̄ᵢ² B(φᵢ) c = 1, B the harmonics), so the residual it reports is ξ̄ at the samples; with the
centre on ω = 0 (ω_c = 0, the default) it is constrained to g′(0) = g′(π) = 0, which puts the
curve's vertical tangents (its θ-extremes, where the phase law needs ω = 0) on ω = 0 exactly, as
on every motion that turns back. The order N is chosen by 5-fold cross-validation (the
one-standard-error rule).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vddo.exceptions import ConfigError
from vddo.phase.orbits import Normalisation, Orbit, Phase, closed_orbit_problem

MAX_ORDER = 32
"""The highest order the cross-validation tries (2N + 1 = 65 coefficients)."""
MIN_SAMPLES = 12
MAX_GAP = np.pi / 3
"""Samples must go around the centre: no gap in angle φ wider than this [rad]."""
MAX_RESIDUAL = 0.05
"""Refused above: RMS of ρ̄ᵢ − r(φᵢ) as a fraction of the normalised half-size (≈ 1)."""
FOLDS = 5
RETRIES = 6
"""Orders tried in all when the cross-validated one's fit fails the orbit checks: the next ones
that are ten times better each (a flat θ-extreme, as the super-ellipse's, needs the error's
slope below ω̄³ there)."""
CV_FLOOR = 1e-9
"""An order whose held-out RMS of ξ̄ is below this is exact enough: the search stops there."""
_GRID = 2048  # φ samples where g > 0 is checked and the extent taken


@dataclass(frozen=True)
class FitReport:
    """How a :class:`FourierOrbit` was fitted: its ``order`` N, the ``samples`` used, the
    radial residual ρ̄ᵢ − r(φᵢ) (normalised units: the curve spans about ±1) as RMS and max,
    the RMS of ξ̄ at the samples, and the cross-validated RMS of ξ̄ per order 0, 1, … (inf where
    the fit of an order was not a closed curve)."""

    order: int
    samples: int
    radial_rms: float
    radial_max: float
    xi_rms: float
    cv: tuple[float, ...] = field(default=())
    chosen: str = "cross-validated"

    def describe(self) -> str:
        tried = f" over 0–{len(self.cv) - 1}" if self.cv else ""
        return (
            f"order {self.order} ({self.chosen}{tried}), {self.samples} samples, radial "
            f"residual RMS {self.radial_rms:.2e} (max {self.radial_max:.2e}) of the normalised "
            f"radius, ξ RMS {self.xi_rms:.2e}"
        )


class FourierOrbit(Orbit):
    """ξ̄ = ρ̄² g(φ) − 1 with g(φ) = c₀ + Σ a_k cos kφ + b_k sin kφ (module docstring):
    ``cosine`` = [c₀, a₁, …, a_N], ``sine`` = [b₁, …, b_N] (dimensionless). Raises
    :class:`ConfigError` unless the coefficients are finite and g > 0 for every φ (else the
    curve does not close in that direction). ``fit`` holds the :class:`FitReport` of an orbit
    fitted by :func:`fit_fourier` (None otherwise)."""

    name = "fourier"

    def __init__(
        self,
        cosine: list[float] | np.ndarray,
        sine: list[float] | np.ndarray | None = None,
        norm: Normalisation | None = None,
        fit: FitReport | None = None,
    ) -> None:
        super().__init__(norm)
        c = np.asarray(cosine, float).ravel()
        s = np.zeros(max(len(c) - 1, 0)) if sine is None else np.asarray(sine, float).ravel()
        if len(c) < 1 or len(s) != len(c) - 1:
            raise ConfigError(
                f"a Fourier orbit needs cosine = [c0, a1, …, aN] and sine = [b1, …, bN] "
                f"(N + 1 and N numbers), got {len(c)} and {len(s)}"
            )
        if not (np.isfinite(c).all() and np.isfinite(s).all()):
            raise ConfigError("the Fourier orbit's coefficients must be finite numbers")
        self.cosine, self.sine, self.fit = c, s, fit
        self._a, self._b = [float(x) for x in c[1:]], [float(x) for x in s]
        phi = np.linspace(0.0, 2 * np.pi, _GRID, endpoint=False)
        g = self.g(phi)
        if not g.min() > 0:
            k = int(np.argmin(g))
            raise ConfigError(
                f"g(φ) = 1/r(φ)² is {g[k]:.3g} ≤ 0 at φ = {np.degrees(phi[k]):.0f}°: the "
                "Fourier orbit's curve does not close in that direction"
            )
        self._extent = float(g.min() ** -0.5)

    def core_spec(self) -> Any:
        return self._spec(
            FourierOrbit,
            "fourier",
            cosine=[float(x) for x in self.cosine],
            sine=[float(x) for x in self.sine],
        )

    @property
    def order(self) -> int:
        return len(self.sine)

    def g(self, phi: Phase) -> np.ndarray:
        """g(φ) = 1/r(φ)² at angles φ [rad]."""
        z = np.exp(1j * np.asarray(phi, float))
        return self._series(z)[0]

    def radius(self, phi: Phase) -> np.ndarray:
        """r(φ): the curve's normalised radius at angles φ [rad]."""
        return np.asarray(self.g(phi)) ** -0.5

    def _series(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(g, g′) at unit complex numbers z = e^{iφ}: the powers zᵏ by repeated products."""
        g = np.full(z.shape, self.cosine[0])
        dg = np.zeros(z.shape)
        zk = np.ones_like(z)
        for k in range(1, self.order + 1):
            zk = zk * z
            a, b = self.cosine[k], self.sine[k - 1]
            g = g + a * zk.real + b * zk.imag
            dg = dg + k * (b * zk.real - a * zk.imag)
        return g, dg

    def _terms(self, tb: Phase, wb: Phase) -> tuple[np.ndarray, ...]:
        t, w = np.broadcast_arrays(np.asarray(tb, float), np.asarray(wb, float))
        rho = np.hypot(t, w)
        at = rho > 0  # at the centre any φ: ρ̄ = 0 multiplies every term that depends on it
        z = np.where(at, (t + 1j * w) / np.where(at, rho, 1.0), 1.0 + 0j)
        g, dg = self._series(z)
        return t, w, g, dg

    def _scalar_terms(self, t: float, w: float) -> tuple[float, float, float, float]:
        """:meth:`_terms` at one point in Python floats: the loop's per-tick call costs a
        tenth of the array form's."""
        rho = (t * t + w * w) ** 0.5
        z = complex(t, w) / rho if rho > 0 else 1.0 + 0j
        g, dg, zk = float(self.cosine[0]), 0.0, 1.0 + 0j
        for k, (a, b) in enumerate(zip(self._a, self._b, strict=True), start=1):
            zk *= z
            g += a * zk.real + b * zk.imag
            dg += k * (b * zk.real - a * zk.imag)
        return t, w, g, dg

    def _any_terms(self, tb: Phase, wb: Phase) -> tuple:
        if np.ndim(tb) == 0 and np.ndim(wb) == 0:
            return self._scalar_terms(float(tb), float(wb))
        return self._terms(tb, wb)

    def xi_bar(self, tb: Phase, wb: Phase) -> Phase:
        t, w, g, _ = self._any_terms(tb, wb)
        return (t * t + w * w) * g - 1.0

    def grad_bar(self, tb: Phase, wb: Phase) -> tuple[Phase, Phase]:
        t, w, g, dg = self._any_terms(tb, wb)
        return 2.0 * t * g - w * dg, 2.0 * w * g + t * dg

    def curve_bar(self, samples: int = 400) -> list[np.ndarray]:
        phi = np.linspace(0.0, 2 * np.pi, samples)
        r = self.radius(phi)
        return [np.c_[r * np.cos(phi), r * np.sin(phi)]]

    def extent_bar(self) -> float:
        return self._extent


def data_normalisation(theta: np.ndarray, omega: np.ndarray) -> Normalisation:
    """The default normalisation of samples: θ_c = their mean θ, ω_c = 0 (a motion turns back
    at ω = 0), and α_θ = 2/(θ_max − θ_min) [1/rad], α_ω = 2/(ω_max − ω_min) [s/rad], so that
    the curve spans a width of 2 (±1 about a symmetric centre) in θ̄ and ω̄."""
    spans = float(np.ptp(theta)), float(np.ptp(omega))
    for name, sp in zip(("θ", "ω"), spans, strict=True):
        if not (np.isfinite(sp) and sp > 0):
            raise ConfigError(f"the samples' {name} does not vary: they trace no closed curve")
    return Normalisation(2.0 / spans[0], 2.0 / spans[1], float(np.mean(theta)), 0.0)


def _basis(phi: np.ndarray, N: int) -> np.ndarray:
    """The harmonics [1, cos φ … cos Nφ, sin φ … sin Nφ] (P × (2N + 1))."""
    k = np.arange(1, N + 1)
    return np.hstack((np.ones((len(phi), 1)), np.cos(np.outer(phi, k)), np.sin(np.outer(phi, k))))


def _nullspace(N: int, constrained: bool) -> np.ndarray:
    """Q whose columns span the coefficients with g′(0) = Σ k b_k = 0 and g′(π) =
    Σ (−1)ᵏ k b_k = 0 (the identity when unconstrained or N = 0)."""
    p = 2 * N + 1
    if not constrained or N == 0:
        return np.eye(p)
    k = np.arange(1, N + 1, dtype=float)
    C = np.zeros((2, p))
    C[0, N + 1 :], C[1, N + 1 :] = k, k * (-1.0) ** k
    _, s, vt = np.linalg.svd(C)
    rank = int((s > 1e-12 * s[0]).sum())
    return np.asarray(vt[rank:].T)


def _solve(M: np.ndarray, r: np.ndarray, Q: np.ndarray, check: np.ndarray) -> np.ndarray | None:
    """The least-squares coefficients of A c ≈ 1 with c = Q y from the normal equations
    (M = AᵀA, r = Aᵀ1: the harmonics are near orthogonal on samples that go around the centre,
    so squaring their condition costs nothing measurable and each fold is a small solve); None
    unless g > 0 on ``check`` (the harmonics at a grid of φ)."""
    try:
        y = np.linalg.solve(Q.T @ M @ Q, Q.T @ r)
    except np.linalg.LinAlgError:
        return None
    c = Q @ y
    return c if np.isfinite(c).all() and (check @ c).min() > 0 else None


def fit_fourier(
    theta: np.ndarray,
    omega: np.ndarray,
    order: int | None = None,
    norm: Normalisation | None = None,
    max_order: int = MAX_ORDER,
) -> FourierOrbit:
    """The :class:`FourierOrbit` through samples θ [rad or m], ω [rad/s or m/s] (1-D, same
    length), in the normalisation ``norm`` (default :func:`data_normalisation`); ``order`` N
    given, or chosen by 5-fold cross-validation (folds interleaved in φ) with the
    one-standard-error rule: the smallest N whose held-out mean ξ̄² is within one standard
    error of the best order's (or below :data:`CV_FLOOR`²). Validated as every orbit
    (:func:`~vddo.phase.orbits.closed_orbit_problem`); where the chosen order's fit fails, the
    next orders ten times better each are tried (:data:`RETRIES` in all). Raises
    :class:`ConfigError` with one line on samples that do not go once around their centre or
    that no closed curve fits."""
    theta, omega = np.asarray(theta, float).ravel(), np.asarray(omega, float).ravel()
    if theta.shape != omega.shape:
        raise ConfigError(f"θ and ω have {theta.size} and {omega.size} samples; give as many")
    if theta.size < MIN_SAMPLES:
        raise ConfigError(f"{theta.size} samples; a closed curve needs at least {MIN_SAMPLES}")
    if not (np.isfinite(theta).all() and np.isfinite(omega).all()):
        raise ConfigError("the samples hold non-finite values (NaN or inf)")
    norm = norm or data_normalisation(theta, omega)
    tb, wb = norm.theta_bar(theta), norm.omega_bar(omega)
    rho2 = tb * tb + wb * wb
    if not rho2.min() > 1e-12:
        raise ConfigError(
            f"a sample sits at the centre (θ_c, ω_c) = ({norm.theta_c:.4g}, {norm.omega_c:.4g})"
        )
    phi = np.arctan2(wb, tb)
    srt = np.sort(phi)
    gap = float(np.max(np.diff(np.r_[srt, srt[0] + 2 * np.pi])))
    if gap > MAX_GAP:
        raise ConfigError(
            f"the samples leave a gap of {np.degrees(gap):.0f}° in angle around the centre "
            f"(θ_c, ω_c) = ({norm.theta_c:.4g}, {norm.omega_c:.4g}) (at most "
            f"{np.degrees(MAX_GAP):.0f}°): they must go once around it"
        )
    constrained = norm.omega_c == 0.0  # then the vertical tangents are put on ω = 0
    cap = min(max_order, max(0, (theta.size // 3 - 1) // 2))
    if order is not None and not 0 <= order <= cap:
        raise ConfigError(f"order {order}: {theta.size} samples allow an order in [0, {cap}]")
    grid = np.linspace(-np.pi, np.pi, 512, endpoint=False)
    cv: list[float] = []
    tries = [order] if order is not None else []
    if order is None:
        mse, se = _cross_validate(phi, rho2, cap, constrained, grid)
        if not np.isfinite(mse).any():
            raise ConfigError("no order of the fit gives a closed curve around the centre")
        cv = [float(np.sqrt(m)) for m in mse]
        b = int(np.argmin(mse))
        # the one-standard-error rule: the smallest order as good as the best within the
        # noise of its estimate (or exact to the floor)
        order = next(N for N, m in enumerate(mse) if m <= max(mse[b] + se[b], CV_FLOOR**2))
        tries = [order]
        for N in range(order + 1, len(cv)):  # then the first order of each tenfold gain
            if cv[N] <= 0.1 * cv[tries[-1]]:
                tries.append(N)
    problem = ""
    for N in tries[:RETRIES]:  # the CV's order, else the better ones, until one is valid
        orbit = _fitted(phi, rho2, N, norm, tuple(cv), grid, raised=N != tries[0])
        problem = closed_orbit_problem(orbit) or ""
        if not problem:
            return orbit
    raise ConfigError(f"the fitted orbit (order {tries[0]}): {problem}")


def _cross_validate(
    phi: np.ndarray, rho2: np.ndarray, cap: int, constrained: bool, grid: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(mean, standard error) of the held-out ξ̄² per order 0, 1, … (inf where a fold's fit is
    not a closed curve), over 5 folds interleaved in φ; the normal equations of each fold are
    the whole's minus its own. Stops at :data:`CV_FLOOR` or after eight orders without a 5 %
    gain."""
    n = phi.size
    fold = np.empty(n, int)
    fold[np.argsort(phi)] = np.arange(n) % FOLDS
    A = rho2[:, None] * _basis(phi, cap)
    parts = [(A[fold == f].T @ A[fold == f], A[fold == f].sum(axis=0)) for f in range(FOLDS)]
    M_all, r_all = sum(p[0] for p in parts), sum(p[1] for p in parts)
    mse: list[float] = []
    se: list[float] = []
    for N in range(cap + 1):
        cols = np.r_[0 : N + 1, cap + 1 : cap + 1 + N]  # [1, cos 1..N, sin 1..N]
        Q, check = _nullspace(N, constrained), _basis(grid, N)
        e2 = np.full(n, np.inf)
        for f, (Mf, rf) in enumerate(parts):
            c = _solve((M_all - Mf)[np.ix_(cols, cols)], (r_all - rf)[cols], Q, check)
            if c is None:
                break
            e2[fold == f] = (A[fold == f][:, cols] @ c - 1.0) ** 2
        ok = bool(np.isfinite(e2).all())
        mse.append(float(e2.mean()) if ok else np.inf)
        se.append(float(e2.std() / np.sqrt(n)) if ok else np.inf)
        cv = np.sqrt(mse)
        if cv.min() <= CV_FLOOR or (N >= 8 and cv[-8:].min() > 0.95 * cv[:-8].min()):
            break
    return np.array(mse), np.array(se)


def _fitted(
    phi: np.ndarray,
    rho2: np.ndarray,
    order: int,
    norm: Normalisation,
    cv: tuple,
    grid: np.ndarray,
    raised: bool = False,
) -> FourierOrbit:
    """The fit of ``order`` to all samples, with its report (refused if it is no curve)."""
    B = rho2[:, None] * _basis(phi, order)
    c = _solve(B.T @ B, B.sum(axis=0), _nullspace(order, norm.omega_c == 0.0), _basis(grid, order))
    if c is None:
        raise ConfigError(f"the fit of order {order} is not a closed curve around the centre")
    g = _basis(phi, order) @ c
    radial = np.sqrt(rho2) - g**-0.5
    chosen = "given" if not cv else "cross-validated"
    if raised:
        chosen += ", raised to pass the orbit checks"
    report = FitReport(
        order=order,
        samples=int(phi.size),
        radial_rms=float(np.sqrt(np.mean(radial**2))),
        radial_max=float(np.max(np.abs(radial))),
        xi_rms=float(np.sqrt(np.mean((rho2 * g - 1.0) ** 2))),
        cv=cv,
        chosen=chosen,
    )
    if report.radial_rms > MAX_RESIDUAL:
        raise ConfigError(
            f"the samples do not lie on one closed curve around their centre (θ_c, ω_c) = "
            f"({norm.theta_c:.4g}, {norm.omega_c:.4g}): the fit's radial residual RMS is "
            f"{report.radial_rms:.3g} of the normalised radius (at most {MAX_RESIDUAL:g})"
        )
    return FourierOrbit(c[: order + 1], c[order + 1 :], norm=norm, fit=report)
