"""The distance of normalised phase points (θ̄, ω̄) to an orbit's curve ξ̄ = 0.

Two ways, the second built on the first:

- :func:`distance_to_curve`: to polylines (a contour of ξ̄ = 0), the nearest vertex by one matrix
  product and the exact distance to the segments around it;
- :func:`distance_to_orbit`: by projection on the orbit's own ξ̄: each point starts at the
  nearest of a cloud of points on the curve (computed once per orbit and kept on it) and is
  refined by Newton steps that keep the foot on ξ̄ = 0 and move it along the curve until P − c
  is normal to it. Every candidate is a point of the curve, so the result is never below the
  true distance. Exact to round-off on curves with a closed form (tested), equal to the
  2000 × 2000 contour's distance to ≤ 1e-6 away from pinch points (where the contour itself
  is off by up to 4e-5), at a fraction of its cost.
"""

from __future__ import annotations

import numpy as np

COARSE = 121
"""Grid of the curve's point cloud per side (the 2000 × 2000 contour cost 0.15–0.3 s)."""
ITERATIONS = 6
SEEDS = 6
"""Nearest cloud points each point starts from."""


def nearest_on_polylines(points: np.ndarray, polylines: list[np.ndarray]):
    """(distance, foot) of each point (P×2) to the polylines: the nearest vertex found with one
    matrix product (|p|² + |a|² − 2 p·a), then the exact distance to the 8 segments around it
    (contour polylines are unevenly spaced, so the nearest segment need not touch the nearest
    vertex)."""
    P = np.asarray(points, float).reshape(-1, 2)
    best = np.full(len(P), np.inf)
    foot = np.full((len(P), 2), np.nan)
    for c in polylines:
        c = np.asarray(c, float)
        if len(c) < 2:
            continue
        d2 = (P**2).sum(axis=1)[:, None] + (c**2).sum(axis=1)[None, :] - 2.0 * P @ c.T
        k = np.argmin(d2, axis=1)
        nseg = len(c) - 1
        closed = np.allclose(c[0], c[-1])
        for off in range(-4, 4):
            j = k + off
            seg0 = np.mod(j, nseg) if closed else np.clip(j, 0, nseg - 1)
            a, b = c[seg0], c[seg0 + 1]
            ab = b - a
            L2 = np.maximum((ab**2).sum(axis=1), 1e-300)
            s = np.clip(((P - a) * ab).sum(axis=1) / L2, 0.0, 1.0)
            f = a + s[:, None] * ab
            d = np.sqrt(((f - P) ** 2).sum(axis=1))
            better = d < best
            best = np.where(better, d, best)
            foot[better] = f[better]
    return best, foot


def distance_to_curve(points: np.ndarray, polylines: list[np.ndarray]) -> np.ndarray:
    """Euclidean distance of each point (P×2) to the polylines (see
    :func:`nearest_on_polylines`)."""
    return nearest_on_polylines(points, polylines)[0]


def curve_cloud(orbit) -> np.ndarray:
    """Points exactly on ξ̄ = 0 (K×2), computed once per orbit and kept on it: the nodes of a
    ``COARSE`` × ``COARSE`` grid within two cells of the curve, each taken onto it by Newton
    steps of ξ̄ along one axis (not along ∇ξ̄, which ends nodes near a saddle on the saddle).
    Unlike a contour's polylines, the cloud has no gap at a pinch point (a saddle of ξ̄ on the
    curve), and every point of it is on the curve."""
    return _kept(orbit, "_curve_cloud", _cloud)


def _cloud(orbit) -> np.ndarray:
    L = 1.3 * orbit.extent_bar()
    g = np.linspace(-L, L, COARSE)
    T, W = np.meshgrid(g, g)
    c = np.c_[T.ravel(), W.ravel()]
    cell = g[1] - g[0]
    with np.errstate(all="ignore"):
        xi = np.asarray(orbit.xi_bar(c[:, 0], c[:, 1]), float) + 0.0 * c[:, 0]
        gt, gw = _grad(orbit, c)
        g = np.sqrt(gt**2 + gw**2)
        # within two cells to first order; near a saddle of ξ̄ (a pinch) |∇ξ̄| → 0 and the
        # second-order term (|∇ξ̄| varies by about max|∇ξ̄|/L per unit length) decides
        near = np.abs(xi) <= 2.0 * cell * (g + 2.0 * cell * np.nanmax(g) / L)
        c = c[near]
        # Newton along one axis (the one ∇ξ̄ points along most): along ∇ξ̄ itself, nodes near a
        # saddle would all end on the saddle; along an axis they land on the branches
        gt, gw = _grad(orbit, c)
        along_t = np.abs(gt) >= np.abs(gw)
        for _ in range(30):
            xi = np.asarray(orbit.xi_bar(c[:, 0], c[:, 1]), float) + 0.0 * c[:, 0]
            gt, gw = _grad(orbit, c)
            gi = np.where(along_t, gt, gw)
            step = np.where(gi != 0, xi / np.where(gi != 0, gi, 1.0), 0.0)
            step = np.clip(step, -cell, cell)
            c[:, 0] -= np.where(along_t, step, 0.0)
            c[:, 1] -= np.where(along_t, 0.0, step)
        xi = np.asarray(orbit.xi_bar(c[:, 0], c[:, 1]), float) + 0.0 * c[:, 0]
        gt, gw = _grad(orbit, c)
        on = np.isfinite(c).all(axis=1) & (np.abs(xi) <= 1e-9 * (np.sqrt(gt**2 + gw**2) + 1.0))
    cloud = np.unique(np.round(c[on], 9), axis=0)  # nodes near a saddle all land on it
    if not len(cloud):  # a curve the grid misses: its contour instead
        cloud = np.vstack(orbit.curve_bar(4 * COARSE))
    return cloud


def distance_to_orbit(points: np.ndarray, orbit, iterations: int = ITERATIONS) -> np.ndarray:
    """Distance of each normalised phase point (P×2) to ξ̄ = 0, by projection on ξ̄ (module
    docstring): from each of the ``SEEDS`` nearest points of :func:`curve_cloud`, Newton on the
    arc length s of f(s) = ½|P − c(s)|², f′ = −(P − c)·t, f″ = 1 + κ (P − c)·n with
    n = ∇ξ̄/|∇ξ̄|, t its left normal and κ = (dn/ds)·t estimated by one difference of n along t;
    each step is followed by a Newton step of ξ̄ along ∇ξ̄ back onto the curve. Every candidate
    is a point of the curve, so each distance is an upper bound of the true one and the
    smallest settled one is kept (several seeds: near a pinch point the nearest cloud points
    may all lie on the other branch). Points where none settles (near a centre of curvature,
    far from any converged motion) take the fine contour's distance, computed only then."""
    P = np.asarray(points, float).reshape(-1, 2)
    C = curve_cloud(orbit)
    d2 = (P**2).sum(axis=1)[:, None] + (C**2).sum(axis=1)[None, :] - 2.0 * P @ C.T
    d = _nearest_feet(orbit, P, C, d2, min(SEEDS, len(C)), iterations)
    # near a pinch point (a seed where |∇ξ̄| is small) the branches crowd: three times the seeds
    gt, gw = _grad(orbit, C)
    g = np.sqrt(gt**2 + gw**2)
    k = min(SEEDS, len(C))  # the same set as a full sort's first SEEDS, at a sixth of its cost
    near_pinch = np.argpartition(d2, k - 1, axis=1)[:, :k] if k < len(C) else np.argsort(d2, axis=1)
    flag = (g[near_pinch] < 0.05 * np.nanmax(g)).any(axis=1)
    if flag.any() and len(C) > SEEDS:
        K = min(3 * SEEDS, len(C))
        d[flag] = np.minimum(d[flag], _nearest_feet(orbit, P[flag], C, d2[flag], K, iterations))
    return d


def _nearest_feet(orbit, P, C, d2, K, iterations):
    """The smallest settled distance from the K nearest cloud points; the fine contour's where
    none settles."""
    idx = np.argpartition(d2, K - 1, axis=1)[:, :K] if K < len(C) else np.argsort(d2, axis=1)
    K = idx.shape[1]
    PP = np.repeat(P, K, axis=0)
    c = C[idx.ravel()]
    d = np.full(len(PP), np.inf)
    todo = np.arange(len(PP))
    for its in (iterations, 5 * iterations):  # the few slow ones get more
        c[todo] = _refine(orbit, PP[todo], c[todo], its)
        dt, ok = _settled(orbit, PP[todo], c[todo])
        d[todo[ok]] = dt[ok]
        todo = todo[~ok]
        if not todo.size:
            break
    d = d.reshape(len(P), K).min(axis=1)
    rest = ~np.isfinite(d)
    if rest.any():
        d[rest] = distance_to_curve(P[rest], fine_curve(orbit))
    return d


def fine_curve(orbit) -> list[np.ndarray]:
    """The 2000 × 2000 contour (today's reference), computed once per orbit where needed."""
    return _kept(orbit, "_fine_curve", lambda o: o.curve_bar(2000))


def _kept(orbit, attr: str, make):
    """``make(orbit)``, computed once and kept on the orbit object (a function of its curve
    only, in normalised coordinates, so a changed normalisation keeps it valid)."""
    value = getattr(orbit, attr, None)
    if value is None:
        value = make(orbit)
        try:
            setattr(orbit, attr, value)
        except AttributeError:  # an orbit with __slots__: computed again next time
            pass
    return value


def _refine(orbit, P, c, iterations: int):
    with np.errstate(all="ignore"):
        for _ in range(iterations):
            c = _onto(orbit, c)
            n, t = _frame(orbit, c)
            r = P - c
            eps = 1e-6
            n1, _ = _frame(orbit, _onto(orbit, c + eps * t))
            kappa = ((n1 - n) * t).sum(axis=1) / eps
            curv = 1.0 + kappa * (r * n).sum(axis=1)
            ds = (r * t).sum(axis=1) / np.maximum(curv, 0.25)  # beyond a focus: damped
            c = c + ds[:, None] * t
        return _onto(orbit, _onto(orbit, c))


def _settled(orbit, P, c):
    """(|P − c|, whether c is on the curve and P − c normal to it, both to round-off)."""
    with np.errstate(all="ignore"):
        _, t = _frame(orbit, c)
        r = P - c
        d = np.sqrt((r**2).sum(axis=1))
        xi = np.asarray(orbit.xi_bar(c[:, 0], c[:, 1]), float) + 0.0 * c[:, 0]
        gt, gw = _grad(orbit, c)
        g = np.sqrt(gt**2 + gw**2)
        ok = (
            np.isfinite(d)
            & (np.abs(xi) <= 1e-12 * np.maximum(g, 1e-300) + 1e-15)
            # f′ ≤ 1e-6: the distance is then off by about f′²/(2f″), at round-off
            & (np.abs((r * t).sum(axis=1)) <= 1e-6 * (1.0 + d))
            & (g > 1e-6)
        )
    return d, ok


def _frame(orbit, c):
    """(n, t): the unit normal ∇ξ̄/|∇ξ̄| and tangent (−n_ω, n_θ) at the points c."""
    gt, gw = _grad(orbit, c)
    g = np.sqrt(gt**2 + gw**2)
    g = np.where(g > 0, g, np.nan)
    n = np.stack((gt / g, gw / g), axis=1)
    return n, np.stack((-n[:, 1], n[:, 0]), axis=1)


def _grad(orbit, c):
    gt, gw = orbit.grad_bar(c[:, 0], c[:, 1])
    z = 0.0 * c[:, 0]
    return np.asarray(gt, float) + z, np.asarray(gw, float) + z


def _onto(orbit, c):
    """One Newton step of ξ̄ along ∇ξ̄: c − ξ̄ ∇ξ̄/|∇ξ̄|²."""
    xi = np.asarray(orbit.xi_bar(c[:, 0], c[:, 1]), float) + 0.0 * c[:, 0]
    gt, gw = _grad(orbit, c)
    g2 = gt**2 + gw**2
    step = np.where(g2 > 0, xi / np.where(g2 > 0, g2, 1.0), 0.0)
    return c - step[:, None] * np.stack((gt, gw), axis=1)
