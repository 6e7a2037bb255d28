"""Where the camera stands: aimed at the centre of the volume the robot sweeps, looking along the
normal of the plane in which the moving tip travels most, a little from above, just far enough
to see the whole swept volume.

Pure geometry (numpy); :mod:`vddo.viz.meshcat_viz` turns a :class:`View` into meshcat's camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FOV_DEG = 75.0
"""meshcat's camera: a vertical field of view of 75° (``PerspectiveCamera(75, …)``). The page
may be wider than tall or not; the fit assumes the horizontal field is no wider (a square)."""
MARGIN = 1.12
"""Room left around the swept volume (the fit uses tan(FOV/2)/MARGIN)."""
ELEVATION_DEG = (20.0, 45.0)
"""The view's elevation above the horizontal is kept in this range [deg]: "slightly from above"
for a motion in a vertical plane, not straight down for one in a horizontal plane."""
PREFER = np.array([0.25, -1.0, 0.15])
"""Tie-break for the side the camera stands on when nothing else decides (a planar arm whose
tip moves in the vertical plane through its base): from −y, as meshcat's default view."""


@dataclass(frozen=True)
class View:
    """centre [m] (the target, world frame); direction (unit, from the centre towards the
    camera); distance [m]; so the camera stands at centre + distance · direction."""

    centre: np.ndarray
    direction: np.ndarray
    distance: float

    @property
    def position(self) -> np.ndarray:
        return self.centre + self.distance * self.direction


def principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(λ, E): the variances λ₁ ≥ λ₂ ≥ λ₃ [m²] of ``points`` (N×3) along its principal axes,
    the columns of E (orthonormal): E[:, 0] is where the points spread most, E[:, 2] the normal
    of the plane they lie closest to."""
    p = np.asarray(points, float).reshape(-1, 3)
    c = p - p.mean(axis=0)
    lam, E = np.linalg.eigh(c.T @ c / max(len(p), 1))
    return lam[::-1].clip(min=0.0), E[:, ::-1]


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else None


def view_normal(tip: np.ndarray | None, swept: np.ndarray, flat: float = 1e-2) -> np.ndarray:
    """The normal n of the plane the tip travels in most (unit, sign not chosen yet).

    The plane holds the tip trace's first principal axis e₁ and its second one e₂. Where the
    trace is a line (λ₂ < ``flat`` λ₁) the line is seen side on, from a horizontal direction:
    e₂ is the vertical (made ⟂ e₁) for a line across, the swept volume's widest horizontal
    direction for a vertical line. With no motion at all, the swept volume's own plane."""
    lam_s, E_s = principal_axes(swept)
    if tip is None or len(tip) < 2:
        return E_s[:, 2]
    lam, E = principal_axes(tip)
    if lam[0] <= 1e-14 * max(1.0, lam_s[0]):
        return E_s[:, 2]
    e1 = E[:, 0]
    if lam[1] >= flat * lam[0]:
        return E[:, 2]
    z = np.array([0.0, 0.0, 1.0])
    if abs(e1[2]) < 0.7:  # a line across: seen side on, the vertical in the view's plane
        e2 = _unit(z - (z @ e1) * e1)
    else:  # a vertical line: the plane through it that the robot spreads widest in
        P = np.eye(3) - np.outer(e1, e1)
        lam_p, E_p = principal_axes(swept @ P)  # the swept volume flattened along e₁
        e2 = _unit(E_p[:, 0] - (E_p[:, 0] @ z) * z) if lam_p[0] > 1e-14 else None
        if e2 is None:  # the robot a vertical line too: any horizontal will do
            e2 = np.array([1.0, 0.0, 0.0])
    return _unit(np.cross(e1, e2))


def _side(n: np.ndarray, tip: np.ndarray | None, swept: np.ndarray, base: np.ndarray):
    """±n: from above where the plane is tilted; else on the side the tip trace lies off the
    robot's base (the trace in front of the robot, not behind it); else :data:`PREFER`'s."""
    if abs(n[2]) > 0.35:
        return n if n[2] > 0 else -n
    scale = float(np.ptp(swept, axis=0).max()) if len(swept) else 1.0
    if tip is not None and len(tip):
        off = float((tip.mean(axis=0) - base) @ n)
        if abs(off) > 0.05 * scale:
            return n if off > 0 else -n
    return n if n @ PREFER >= 0 else -n


def _elevate(d: np.ndarray, tip: np.ndarray | None) -> np.ndarray:
    """``d`` turned about the horizontal axis ⟂ d until its elevation lies in
    :data:`ELEVATION_DEG` (a vertical ``d`` leans towards the side across the tip's motion)."""
    lo, hi = np.radians(ELEVATION_DEG)
    h = _unit(np.array([d[0], d[1], 0.0]))
    if h is None:  # straight down or up: lean across the tip's main motion
        e1 = principal_axes(tip)[1][:, 0] if tip is not None and len(tip) > 1 else None
        h = _unit(np.cross([0.0, 0.0, 1.0], e1)) if e1 is not None else None
        if h is None:
            h = _unit(np.array([PREFER[0], PREFER[1], 0.0]))
        h = h if h @ PREFER >= 0 else -h
    el = float(np.clip(np.arcsin(np.clip(d[2], -1.0, 1.0)), lo, hi))
    return np.cos(el) * h + np.sin(el) * np.array([0.0, 0.0, 1.0])


def fit_distance(
    points: np.ndarray, centre: np.ndarray, d: np.ndarray, fov_deg: float = FOV_DEG
) -> float:
    """The smallest distance D [m] along ``d`` from ``centre`` at which a camera looking at
    ``centre`` sees every point inside its field of view (with :data:`MARGIN`): for each point
    p, with r = p − centre split on the view's axes (u right, v up, w = d towards the camera),
    the point's depth is D − r·w and it is seen when max(|r·u|, |r·v|) ≤ t (D − r·w), t =
    tan(fov/2)/MARGIN; so D = maxₚ (r·w + max(|r·u|, |r·v|)/t). Without extent, 1 m."""
    r = np.asarray(points, float).reshape(-1, 3) - centre
    u = _unit(np.cross([0.0, 0.0, 1.0], d))
    if u is None:
        u = np.array([1.0, 0.0, 0.0])
    v = np.cross(d, u)
    t = np.tan(np.radians(fov_deg) / 2.0) / MARGIN
    D = float(np.max(r @ d + np.maximum(np.abs(r @ u), np.abs(r @ v)) / t)) if len(r) else 0.0
    extent = float(np.linalg.norm(np.ptp(r, axis=0))) if len(r) else 0.0
    if extent <= 1e-9:
        return 1.0
    # a camera inside the volume's box would see nothing whole; its near plane is 1 cm
    return max(D, 0.02)


def frame_view(swept: np.ndarray, tip: np.ndarray | None = None, base=None) -> View:
    """The view of a run: ``swept`` (N×3) points on the robot over the run (its geometry's
    corners, its frames) [m], ``tip`` (M×3) the moving tip's trace [m], ``base`` the robot's root
    [m] (default the origin). See the module docstring."""
    swept = np.asarray(swept, float).reshape(-1, 3)
    tip = None if tip is None or len(tip) == 0 else np.asarray(tip, float).reshape(-1, 3)
    pts = swept if tip is None else np.vstack([swept, tip])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    base = np.zeros(3) if base is None else np.asarray(base, float)
    d = _elevate(_side(view_normal(tip, pts), tip, pts, base), tip)
    return View(centre, d, fit_distance(pts, centre, d))
