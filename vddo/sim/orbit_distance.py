"""The distance of normalised phase points (θ̄, ω̄) to an orbit's curve ξ̄ = 0.

Three ways, each built on the one before:

- :func:`distance_to_curve`: to polylines (a contour of ξ̄ = 0), the nearest vertex by one matrix
  product and the exact distance to the segments around it;
- :func:`distance_multi_seed`: by projection on the orbit's own ξ̄: each point starts at the
  nearest of a cloud of points on the curve (computed once per orbit and kept on it) and is
  refined by Newton steps that keep the foot on ξ̄ = 0 and move it along the curve until P − c
  is normal to it. Every candidate is a point of the curve, so the result is never below the
  true distance. Exact to round-off on curves with a closed form (tested), equal to the
  2000 × 2000 contour's distance to ≤ 1e-6 away from pinch points (where the contour itself
  is off by up to 4e-5), at a fraction of its cost;
- :func:`distance_to_orbit`: the same distances (≤ 1e-9) from one seed per point where a test
  on the cloud points around shows that seed's foot to be the nearest, at a tenth of the cost.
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


BUCKET = 4.0
"""Side of the cloud's buckets, in grid cells: a point is answered from the 3 × 3 buckets
around it, so from the cloud points within ``BUCKET`` cells of it."""
MARGIN = 1.5
"""Cells added to a foot's distance to reach every cloud point that could show a nearer foot:
every point of the curve is within 0.65 cell of a cloud point (measured on each built-in
orbit), so a nearer foot X has a cloud point within |P − X| + 0.65 cell < d + ``MARGIN``."""


def distance_to_orbit(points: np.ndarray, orbit, iterations: int = ITERATIONS) -> np.ndarray:
    """Distance of each normalised phase point (P×2) to ξ̄ = 0: :func:`distance_multi_seed`'s
    result (to round-off, tested ≤ 1e-9) from one seed per point where that is certain.

    Each point P starts from its nearest cloud point (found among the 3 × 3 buckets around it,
    not in a P × K distance matrix) and takes the same Newton steps. Its foot F, at distance d,
    is the nearest point of the curve — the one the multi-seed search finds — if every cloud
    point within d + ``MARGIN`` cells of P has a normal within 60° of F's and none is near a
    pinch (|∇ξ̄| < 5 % of its largest on the cloud): a nearer foot would put a cloud point of
    its own inside that disk, and a nearer branch facing P, or the curve folding back
    towards P, has its normal turned by more than 60° (along a line from P, ξ̄ changes sign
    at every crossing, so the branches alternate in orientation). Points not so certified —
    a foot that does not settle, a disk beyond the buckets (far from the curve), a pinch near —
    take the multi-seed search in one pass (:func:`_seeded_once`), and the points none of
    whose seeds settle :func:`distance_multi_seed` itself. On the default run 93 % of the
    points are certified (the rest pass the letter's pinch points)."""
    P = np.asarray(points, float).reshape(-1, 2)
    d = np.full(len(P), np.nan)
    C, normal, pinch, lo, size, nb, starts = _cloud_index(orbit)
    finite = np.isfinite(P).all(axis=1)
    b = np.floor((np.where(finite[:, None], P, lo) - lo) / size)
    b = np.clip(b, -1, nb).astype(np.int64)
    inside = finite & (b >= 1).all(axis=1) & (b <= nb - 2).all(axis=1)
    pi, cj = _pairs(np.flatnonzero(inside), b, nb, starts)
    fast = np.zeros(len(P), bool)
    if pi.size:
        # one column at a time: a gather of rows of a P×2 array is ten times slower
        px, py, cx, cy = P[:, 0].copy(), P[:, 1].copy(), C[:, 0].copy(), C[:, 1].copy()
        dd = (px[pi] - cx[cj]) ** 2 + (py[pi] - cy[cj]) ** 2
        best = np.full(len(P), np.inf)
        np.minimum.at(best, pi, dd)
        seed = np.full(len(P), -1)
        hit = dd == best[pi]
        seed[pi[hit]] = cj[hit]
        ii = np.flatnonzero(seed >= 0)
        foot = _refine(orbit, P[ii], C[seed[ii]], iterations)
        di, ok = _settled(orbit, P[ii], foot)
        n_foot, _ = _frame(orbit, foot)
        d[ii] = di
        reach = np.full(len(P), -np.inf)
        reach[ii] = di + MARGIN * size / BUCKET
        fast[ii] = ok & (reach[ii] <= size)  # the disk within the 3 × 3 buckets
        nx, ny = np.zeros(len(P)), np.zeros(len(P))
        nx[ii], ny[ii] = n_foot[:, 0], n_foot[:, 1]
        near = dd <= reach[pi] ** 2
        turned = normal[0][cj] * nx[pi] + normal[1][cj] * ny[pi] < 0.5
        fast[pi[near & (turned | pinch[cj])]] = False
    d[~fast] = np.nan
    rest = np.flatnonzero(~fast & finite)
    if rest.size:
        d[rest] = _seeded_once(orbit, P[rest], iterations)
    rest = np.flatnonzero(np.isnan(d) & finite)
    if rest.size:
        d[rest] = distance_multi_seed(P[rest], orbit, iterations)
    return d


def _seeded_once(orbit, P, iterations):
    """:func:`distance_multi_seed` with the longer second pass only for points none of whose
    seeds settled in the first (tested equal, ≤ 1e-9, on the points it sees: near the curve,
    a pinch near): the same seeds — the ``SEEDS`` nearest cloud points, 3 × ``SEEDS`` where a
    pinch point is among them —, the smallest settled distance; NaN where none settles."""
    C = curve_cloud(orbit)
    out = np.full(len(P), np.nan)
    if len(C) <= 3 * SEEDS:
        return out
    d2 = (P**2).sum(axis=1)[:, None] + (C**2).sum(axis=1)[None, :] - 2.0 * P @ C.T
    pinch = _cloud_index(orbit)[2]
    idx = np.argpartition(d2, 3 * SEEDS - 1, axis=1)[:, : 3 * SEEDS]
    six = np.argpartition(d2, SEEDS - 1, axis=1)[:, :SEEDS]
    flag = pinch[six].any(axis=1)
    owner = np.r_[
        np.repeat(np.flatnonzero(flag), 3 * SEEDS), np.repeat(np.flatnonzero(~flag), SEEDS)
    ]
    seeds = np.r_[idx[flag].ravel(), six[~flag].ravel()]
    PP = P[owner]
    c = _refine(orbit, PP, C[seeds], iterations)
    dk, ok = _settled(orbit, PP, c)
    dk = np.where(ok, dk, np.inf)
    best = np.full(len(P), np.inf)
    np.minimum.at(best, owner, dk)
    again = ~np.isfinite(best[owner]) & ~ok  # the seeds of a point none of whose settled
    if again.any():
        d5, ok5 = _settled(orbit, PP[again], _refine(orbit, PP[again], c[again], 5 * iterations))
        np.minimum.at(best, owner[again], np.where(ok5, d5, np.inf))
    out[np.isfinite(best)] = best[np.isfinite(best)]
    return out


def _pairs(rows, b, nb, starts):
    """(point, cloud point) index pairs of the cloud points in the 3 × 3 buckets around each
    point of ``rows`` (bucket b: P×2 integers; the cloud sorted by bucket, ``starts`` its
    offsets)."""
    if not rows.size:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    off = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)])
    key = (b[rows, None, 0] + off[:, 0]) * nb + (b[rows, None, 1] + off[:, 1])  # rows × 9
    s, e = starts[key].ravel(), starts[key + 1].ravel()
    cnt = e - s
    total = int(cnt.sum())
    first = np.cumsum(cnt) - cnt
    cj = np.arange(total) - np.repeat(first - s, cnt)
    pi = np.repeat(np.repeat(rows, 9), cnt)
    return pi, cj


def _cloud_index(orbit):
    """The cloud sorted into square buckets of ``BUCKET`` grid cells, kept on the orbit:
    (cloud K×2, the unit normals' two columns, near-a-pinch flags K, lower corner, bucket
    side, buckets per side, offsets of each bucket's points)."""
    return _kept(orbit, "_cloud_index_", _index)


def _index(orbit):
    C = curve_cloud(orbit)
    L = 1.3 * orbit.extent_bar()
    cell = 2.0 * L / (COARSE - 1)
    size = BUCKET * cell
    lo = C.min(axis=0) - 2.5 * size  # a ring of empty buckets around the cloud
    nb = int(np.ceil((C.max(axis=0) - lo).max() / size)) + 3
    b = np.floor((C - lo) / size).astype(np.int64)
    key = b[:, 0] * nb + b[:, 1]
    order = np.argsort(key, kind="stable")
    C, key = C[order], key[order]
    starts = np.searchsorted(key, np.arange(nb * nb + 1))
    with np.errstate(all="ignore"):
        normal, _ = _frame(orbit, C)
        gt, gw = _grad(orbit, C)
    g = np.sqrt(gt**2 + gw**2)
    pinch = ~(g >= 0.05 * np.nanmax(g)) | ~np.isfinite(normal).all(axis=1)
    normal = np.nan_to_num(normal)
    return C, (normal[:, 0].copy(), normal[:, 1].copy()), pinch, lo, size, nb, starts


def distance_multi_seed(points: np.ndarray, orbit, iterations: int = ITERATIONS) -> np.ndarray:
    """Distance of each normalised phase point (P×2) to ξ̄ = 0, by projection on ξ̄ (module
    docstring), the reference :func:`distance_to_orbit` equals and falls back on: from each of
    the ``SEEDS`` nearest points of :func:`curve_cloud`, Newton on the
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
    """The Newton steps of :func:`distance_multi_seed` from the feet c (N×2) of the points P,
    one coordinate array at a time (a third of the calls of N×2 arrays, the same arithmetic)."""
    px, py = P[:, 0], P[:, 1]
    x, y = c[:, 0], c[:, 1]
    eps = 1e-6
    with np.errstate(all="ignore"):
        for _ in range(iterations):
            x, y = _onto_xy(orbit, x, y)
            nx, ny = _frame_xy(orbit, x, y)
            tx, ty = -ny, nx
            rx, ry = px - x, py - y
            n1x, n1y = _frame_xy(orbit, *_onto_xy(orbit, x + eps * tx, y + eps * ty))
            kappa = ((n1x - nx) * tx + (n1y - ny) * ty) / eps
            curv = 1.0 + kappa * (rx * nx + ry * ny)
            ds = (rx * tx + ry * ty) / np.maximum(curv, 0.25)  # beyond a focus: damped
            x, y = x + ds * tx, y + ds * ty
        x, y = _onto_xy(orbit, *_onto_xy(orbit, x, y))
    return np.stack((x, y), axis=1)


def _settled(orbit, P, c):
    """(|P − c|, whether c is on the curve and P − c normal to it, both to round-off)."""
    x, y = c[:, 0], c[:, 1]
    with np.errstate(all="ignore"):
        nx, ny = _frame_xy(orbit, x, y)
        rx, ry = P[:, 0] - x, P[:, 1] - y
        d = np.sqrt(rx**2 + ry**2)
        xi = np.asarray(orbit.xi_bar(x, y), float) + 0.0 * x
        gt, gw = _grad_xy(orbit, x, y)
        g = np.sqrt(gt**2 + gw**2)
        ok = (
            np.isfinite(d)
            & (np.abs(xi) <= 1e-12 * np.maximum(g, 1e-300) + 1e-15)
            # f′ ≤ 1e-6: the distance is then off by about f′²/(2f″), at round-off
            & (np.abs(rx * -ny + ry * nx) <= 1e-6 * (1.0 + d))
            & (g > 1e-6)
        )
    return d, ok


def _frame(orbit, c):
    """(n, t): the unit normal ∇ξ̄/|∇ξ̄| and tangent (−n_ω, n_θ) at the points c (N×2)."""
    nx, ny = _frame_xy(orbit, c[:, 0], c[:, 1])
    return np.stack((nx, ny), axis=1), np.stack((-ny, nx), axis=1)


def _frame_xy(orbit, x, y):
    """The unit normal ∇ξ̄/|∇ξ̄| at (x, y), as its two coordinate arrays (NaN where ∇ξ̄ = 0)."""
    gt, gw = _grad_xy(orbit, x, y)
    g = np.sqrt(gt**2 + gw**2)
    g = np.where(g > 0, g, np.nan)
    return gt / g, gw / g


def _grad(orbit, c):
    return _grad_xy(orbit, c[:, 0], c[:, 1])


def _grad_xy(orbit, x, y):
    gt, gw = orbit.grad_bar(x, y)
    z = 0.0 * x
    return np.asarray(gt, float) + z, np.asarray(gw, float) + z


def _onto_xy(orbit, x, y):
    """One Newton step of ξ̄ along ∇ξ̄: c − ξ̄ ∇ξ̄/|∇ξ̄|², c = (x, y)."""
    xi = np.asarray(orbit.xi_bar(x, y), float) + 0.0 * x
    gt, gw = _grad_xy(orbit, x, y)
    g2 = gt**2 + gw**2
    step = np.where(g2 > 0, xi / np.where(g2 > 0, g2, 1.0), 0.0)
    return x - step * gt, y - step * gw
