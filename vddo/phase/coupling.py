"""A Kuramoto coupling that keeps phase coordinates in step by changing the speed at which each
runs around its orbit (derivation, what is proved and what is measured:
docs/phase_coordinates.md).

A phase-space orbit fixes its own timing (θ̇ = ω is kinematic: on ξ(θ̄, ω̄) = 0 the speed along
the curve is set), so the coupling changes the *time scale* of each coordinate's orbit instead:
coordinate i follows its orbit in the time τ_i with dτ_i/dt = λ_i > 0, i.e. the orbit scaled in
ω by λ_i (the θ range unchanged). In normalised coordinates ω̄'_i = α_ω(ω_i/λ_i − ω_c) and the
phase angle

    φ_i = atan2(−ω̄'_i, θ̄_i) ∈ (−π, π]  [rad]

increases along the direction of travel (θ̇ = ω: clockwise in the (θ̄, ω̄) plane; φ = 0 at the
rest point of largest θ̄). With the pairs (i, j), offsets Δ_ij and gain κ [1/s],

    e_ij = wrap(φ_j − φ_i − Δ_ij),   c_i = Σ_{(i,j)} sin e_ij − Σ_{(j,i)} sin e_ji,
    λ_i = 1 + (κ/Ω_i) c_i,   Ω_i = α_θ,i/α_ω,i,

solved for λ (φ depends on λ; Newton steps, a contraction for κ p_i ≤ Ω_i/2 with p_i the pairs
of coordinate i, which also keeps λ_i in [1/2, 3/2]). On a circle's time-scaled orbit
φ̇_i = λ_i Ω_i = Ω_i + κ c_i exactly: the phase errors obey the Kuramoto network. The law then
asks ω̇_i = λ_i² u'_i + λ̇_i ω_i/λ_i, u'_i its own law at (θ_i, ω_i/λ_i) (the time scaling of
θ̈ = u'), with λ̇_i from those phase rates.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from vddo.core import core as _core
from vddo.exceptions import ConfigError
from vddo.phase.orbits import Orbit

NEWTON_STEPS = 30
NEWTON_TOL = 1e-13


def _index(i: object) -> bool:
    return isinstance(i, int | np.integer) and not isinstance(i, bool)


def wrap(angle: ArrayLike) -> np.ndarray:
    """The angle in (−π, π] [rad]."""
    a = np.asarray(angle, float)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def phase_angles(
    orbits: Sequence[Orbit], theta: ArrayLike, omega: ArrayLike, scale: ArrayLike = 1.0
) -> np.ndarray:
    """φ_i = atan2(−ω̄'_i, θ̄_i) [rad] of each coordinate on its orbit's normalised plane, with
    ω̄' = α_ω(ω/λ − ω_c) for the time scale λ = ``scale`` (``theta``, ``omega``: k values, or
    K×k for a run)."""
    th, om = np.asarray(theta, float), np.asarray(omega, float) / np.asarray(scale, float)
    tb = np.stack([o.norm.theta_bar(th[..., i]) for i, o in enumerate(orbits)], axis=-1)
    wb = np.stack([o.norm.omega_bar(om[..., i]) for i, o in enumerate(orbits)], axis=-1)
    return np.arctan2(-wb, tb)


class PhaseCoupling:
    """The coupling of k phase coordinates on their orbits (see the module docstring).

    Args:
        orbits: the k orbits, one per coordinate (their normalisations define θ̄, ω̄, Ω).
        pairs: (i, j) index pairs of coupled coordinates, 0-based; None: the chain (0, 1),
            (1, 2) … (k − 2, k − 1).
        phase_offset: Δ_ij [rad], the target of φ_j − φ_i: one number for every pair, or one
            per pair.
        gain: κ [1/s] > 0, at most Ω_i/(2 p_i) for every coordinate (p_i its pairs). One pair
            of equal Ω locks at the rate 2κ (ė = −2κ sin e on the orbits).

    Raises:
        ConfigError: an index out of range, a pair of a coordinate with itself or given twice,
            offsets not one per pair, or a gain that is not in (0, Ω_i/(2 p_i)].
    """

    def __init__(
        self,
        orbits: Sequence[Orbit],
        pairs: Sequence[Sequence[int]] | None = None,
        phase_offset: float | Sequence[float] = 0.0,
        gain: float = 1.0,
    ) -> None:
        self.orbits = list(orbits)
        k = len(self.orbits)
        if k < 2:
            raise ConfigError(f"a phase coupling needs at least two coordinates, got {k}")
        if pairs is None:
            pairs = [(i, i + 1) for i in range(k - 1)]
        self.pairs: list[tuple[int, int]] = []
        for p in pairs:
            ok = len(p) == 2 and all(_index(i) and 0 <= i < k for i in p)
            if not ok or p[0] == p[1]:
                raise ConfigError(
                    f"coupling pair {list(p)!r}: two different coordinate indices in [0, {k - 1}]",
                    value=list(p),
                )
            pair = (int(p[0]), int(p[1]))
            if pair in self.pairs or pair[::-1] in self.pairs:
                raise ConfigError(f"coupling pair {list(pair)!r} is given twice", value=list(p))
            self.pairs.append(pair)
        if not self.pairs:
            raise ConfigError("a phase coupling needs at least one pair")
        off = np.atleast_1d(np.asarray(phase_offset, float))
        if off.size == 1:
            off = np.full(len(self.pairs), off[0])
        if off.shape != (len(self.pairs),) or not np.isfinite(off).all():
            raise ConfigError(
                f"phase_offset: one finite angle [rad] or one per pair ({len(self.pairs)}), "
                f"got {np.asarray(phase_offset).tolist()!r}",
                value=np.asarray(phase_offset).tolist(),
            )
        self.phase_offset = off
        # B[i, p] = +1 where coordinate i is the first of pair p, −1 the second (c = B sin e)
        self._B = np.zeros((k, len(self.pairs)))
        for q, (i, j) in enumerate(self.pairs):
            self._B[i, q], self._B[j, q] = 1.0, -1.0
        self.rate = np.array([o.norm.alpha_theta / o.norm.alpha_omega for o in self.orbits])
        per = np.abs(self._B).sum(axis=1)  # p_i, the pairs of each coordinate
        bound = float(np.min(self.rate[per > 0] / (2.0 * per[per > 0])))
        if not (np.isfinite(gain) and 0 < gain <= bound * (1 + 1e-12)):
            raise ConfigError(
                f"coupling gain must be in (0, {bound:.4g}] [1/s] (Ω_i/(2 p_i): the orbits' "
                f"speed factors stay in [1/2, 3/2]), got {gain!r}",
                value=gain,
            )
        self.gain = float(gain)
        n = [o.norm for o in self.orbits]
        self._at, self._aw = (
            np.array([x.alpha_theta for x in n]),
            np.array([x.alpha_omega for x in n]),
        )
        self._thc, self._wc = np.array([x.theta_c for x in n]), np.array([x.omega_c for x in n])

    @property
    def k(self) -> int:
        return len(self.orbits)

    def core_spec(self) -> Any:
        """``_core.CouplingSpec`` (pairs, one offset per pair, gain; the orbits' normalisations
        are the laws' in the core: ``Coupling`` in ``vddo/core/coordinates_law.hpp``), None for a
        subclass."""
        if type(self) is not PhaseCoupling or _core is None:
            return None
        return _core.CouplingSpec(
            pairs=list(self.pairs), phase_offset=self.phase_offset.tolist(), gain=self.gain
        )

    def phases(self, theta: ArrayLike, omega: ArrayLike, scale: ArrayLike = 1.0) -> np.ndarray:
        """φ ∈ R^k (or K×k) [rad] at the time scales ``scale``."""
        return phase_angles(self.orbits, theta, omega, scale)

    def differences(self, phi: np.ndarray) -> np.ndarray:
        """wrap(φ_j − φ_i) per pair [rad] (p, or K×p)."""
        return wrap(phi @ -self._B)

    def errors(self, phi: np.ndarray) -> np.ndarray:
        """e = wrap(φ_j − φ_i − Δ) per pair [rad] (p, or K×p)."""
        return wrap(phi @ -self._B - self.phase_offset)

    def scales(
        self, theta: ArrayLike, omega: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(λ, λ̇ [1/s], φ, e) at the coordinates' (θ, ω) ∈ R^k each: λ = 1 + (κ/Ω)c(φ(λ)) by
        Newton steps from λ = 1 (to 1e-13), λ̇ = (κ/Ω)ċ from the rates φ̇ = λΩ of the
        time-scaled orbits."""
        th, om = np.asarray(theta, float), np.asarray(omega, float)
        B, g, aw = self._B, self.gain / self.rate, self._aw
        tb = self._at * (th - self._thc)
        lam, eye, BT = np.ones(self.k), np.eye(self.k), B.T
        for _ in range(NEWTON_STEPS):
            y = -aw * (om / lam - self._wc)  # −ω̄'
            phi = np.arctan2(y, tb)
            e = wrap(phi @ -B - self.phase_offset)
            G = lam - 1.0 - g * (B @ np.sin(e))
            if np.abs(G).max() < NEWTON_TOL:
                break
            r2 = tb * tb + y * y
            dphi = tb * aw * om / (lam * lam * np.maximum(r2, 1e-300))  # ∂φ/∂λ
            # dG/dλ = I + diag(κ/Ω) B diag(cos e) Bᵀ diag(∂φ/∂λ)
            D = eye + (g[:, None] * (B * np.cos(e)) @ BT) * dphi[None, :]
            lam = np.minimum(np.maximum(lam - np.linalg.solve(D, G), 0.5), 1.5)
        de = (lam * self.rate) @ -B  # ė on the time-scaled orbits, φ̇ = λΩ
        lam_dot = g * (B @ (np.cos(e) * de))
        return lam, lam_dot, phi, e
