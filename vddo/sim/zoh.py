"""The sampled constraint loop under zero-order hold: its one-tick map, spectral radius and
stability limit (see :mod:`vddo.sim.stability`).

The map of ẍ = −A_K x_k − A_D ẋ_k held over ΔT is 2m×2m. Where one basis diagonalises A_K and
A_D (they commute: scalar gains, K = kI and D = dI, or the inertia-shaped automatic ones, both ∝
Λ_x(q*)), every block is a polynomial in one matrix and the map is, in that basis, m independent
2×2 maps with the paired eigenvalues (a_i, d_i) of A_K and A_D: ρ(ΔT) costs O(m) per ΔT after one
m×m eigendecomposition. Otherwise each ρ(ΔT) is one dense 2m×2m eigenvalue problem, O(m³), and
the stability limit is searched with a bounded number of them.
"""

from __future__ import annotations

import numpy as np

_MODAL_TOL = 1e-9  # relative residual of the common diagonalisation that is accepted as exact
_DENSE_CHEAP_M = 16  # below this many constraints a dense ρ(ΔT) costs microseconds
_DENSE_REL_TOL = 1e-4  # relative width of the stability limit's bracket on the dense path
_DENSE_FACTOR = 4.0  # its geometric scan's ratio


def zoh_matrix(dt: float, A_K: np.ndarray, A_D: np.ndarray) -> np.ndarray:
    """The exact one-tick map of ẍ = −A_K x_k − A_D ẋ_k held over dt (m×m blocks)."""
    return zoh_matrices(np.array([dt]), A_K, A_D)[0]


def zoh_matrices(dts: np.ndarray, A_K: np.ndarray, A_D: np.ndarray) -> np.ndarray:
    """:func:`zoh_matrix` at each of the periods ``dts`` (a stack, (len, 2m, 2m))."""
    m = A_K.shape[0]
    T = np.asarray(dts, float)[:, None, None]
    out = np.empty((T.shape[0], 2 * m, 2 * m))  # block by block (np.block costs 10× more)
    h2 = 0.5 * T**2
    np.multiply(-h2, A_K, out=out[:, :m, :m])
    np.multiply(-h2, A_D, out=out[:, :m, m:])
    np.multiply(-T, A_K, out=out[:, m:, :m])
    np.multiply(-T, A_D, out=out[:, m:, m:])
    idx = np.arange(m)
    out[:, idx, idx] += 1.0
    out[:, idx, m + idx] += T[:, :, 0]
    out[:, m + idx, m + idx] += 1.0
    return out


def modal_pairs(A_K: np.ndarray, A_D: np.ndarray):
    """The paired eigenvalues (a, d) of A_K and A_D in a basis that diagonalises both, or None
    where there is none (they do not commute, or are not diagonalisable): the common
    eigenvectors are those of a generic combination of the two, checked by the residual."""
    A_K, A_D = np.asarray(A_K, float), np.asarray(A_D, float)
    nk, nd = np.linalg.norm(A_K), np.linalg.norm(A_D)
    scale = max(nk, nd)
    if not np.isfinite(scale):
        return None
    if scale == 0.0:
        z = np.zeros(A_K.shape[0], complex)
        return z, z.copy()
    if np.linalg.norm(A_K @ A_D - A_D @ A_K) > _MODAL_TOL * max(nk * nd, 1e-300):
        return None
    # an irrational weight: equal eigenvalues of the combination then mean equal pairs
    C = A_K / max(nk, 1e-300) + 0.7548776662466927 * A_D / max(nd, 1e-300)
    try:
        _, V = np.linalg.eig(C)
        Vi = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        return None
    TK, TD = Vi @ A_K @ V, Vi @ A_D @ V
    a, d = np.diag(TK).copy(), np.diag(TD).copy()
    off = np.linalg.norm(TK - np.diag(a)) / max(nk, 1e-300) + np.linalg.norm(TD - np.diag(d)) / max(
        nd, 1e-300
    )
    if not off <= _MODAL_TOL * A_K.shape[0]:
        return None
    return a, d


def modal_radii(dts, a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """ρ(ΔT) for each ΔT in ``dts`` from the modal pairs: each mode's 2×2 map
    [[1 − ΔT²a/2, ΔT − ΔT²d/2], [−ΔT a, 1 − ΔT d]] has trace 2 − ΔT d − ΔT²a/2 and
    determinant 1 − ΔT d + ΔT²a/2."""
    T = np.asarray(dts, float)[:, None]
    half_tr = 1.0 - 0.5 * T * d - 0.25 * T * T * a
    det = 1.0 - T * d + 0.5 * T * T * a
    disc = np.sqrt(half_tr * half_tr - det + 0j)
    r = np.maximum(np.abs(half_tr + disc), np.abs(half_tr - disc))
    return r.max(axis=1) if r.shape[1] else np.zeros(T.shape[0])


def dense_radii(dts, A_K: np.ndarray, A_D: np.ndarray) -> np.ndarray:
    return np.abs(np.linalg.eigvals(zoh_matrices(np.asarray(dts, float), A_K, A_D))).max(axis=1)


class RadiusFunction:
    """ρ(ΔT) of one (A_K, A_D): modal where :func:`modal_pairs` finds a common basis, dense
    otherwise; ``evaluations`` counts the dense eigenvalue problems solved, and ``tick`` (if
    given) is called with each such count (a progress bar)."""

    def __init__(self, A_K: np.ndarray, A_D: np.ndarray, tick=None):
        self.A_K, self.A_D, self.m = A_K, A_D, A_K.shape[0]
        self.pairs = modal_pairs(A_K, A_D)
        self.evaluations, self.tick = 0, tick

    @property
    def cheap(self) -> bool:
        return self.pairs is not None or self.m <= _DENSE_CHEAP_M

    def __call__(self, dts) -> np.ndarray:
        dts = np.atleast_1d(np.asarray(dts, float))
        if self.pairs is not None:
            return modal_radii(dts, *self.pairs)
        self.evaluations += len(dts)
        if self.tick is not None:
            self.tick(len(dts))
        return dense_radii(dts, self.A_K, self.A_D)


def zoh_spectral_radius(dt: float, A_K: np.ndarray, A_D: np.ndarray) -> float:
    return float(RadiusFunction(A_K, A_D)(dt)[0])


def dense_limit_evaluations() -> int:
    """How many dense ρ(ΔT) a stability-limit search costs at most on the dense path."""
    bisections = np.log2(np.log(_DENSE_FACTOR) / _DENSE_REL_TOL)
    return 1 + _scan_grid(1.0, _DENSE_FACTOR).size + int(np.ceil(bisections))


def _scan_grid(dt: float, factor: float) -> np.ndarray:
    T0 = dt * 1e-3
    Ts = T0 * factor ** np.arange(1, int(np.ceil(np.log(1e6) / np.log(factor))) + 2)
    return Ts[Ts <= 1e3 * dt * factor]


def zoh_stability_limit(dt: float, A_K: np.ndarray, A_D: np.ndarray, rho=None) -> float:
    """The smallest ΔT [s] at which the sampled loop's spectral radius reaches 1, inf if none
    up to 1000·dt. Where ρ(ΔT) is cheap (modal, or few constraints) a geometric scan by 1.25
    from dt/1000, then nine 16-point refinements of the bracket (~1e-11 relative); on the dense
    path (a 2m×2m eigenvalue problem each) a scan by 4, then bisection to 1e-4 relative: at
    most :func:`dense_limit_evaluations` problems. ``rho``: a :class:`RadiusFunction` to use."""
    rho = RadiusFunction(A_K, A_D) if rho is None else rho
    tol = 1.0 - 1e-12
    T0 = dt * 1e-3
    if rho(T0)[0] >= tol:
        return 0.0
    Ts = _scan_grid(dt, 1.25 if rho.cheap else _DENSE_FACTOR)
    bad = np.flatnonzero(rho(Ts) >= tol)
    if not bad.size:
        return float("inf")
    j = bad[0]
    lo, hi = (Ts[j - 1] if j else T0), Ts[j]
    if rho.cheap:
        for _ in range(9):
            grid = np.linspace(lo, hi, 17)[1:]  # ends at hi, which is unstable
            j = np.flatnonzero(rho(grid) >= tol)[0]
            lo, hi = (grid[j - 1] if j else lo), grid[j]
        return float(hi)
    while hi > lo * (1.0 + _DENSE_REL_TOL):
        mid = np.sqrt(lo * hi)
        lo, hi = (lo, mid) if rho(mid)[0] >= tol else (mid, hi)
    return float(hi)
