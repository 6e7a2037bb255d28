"""The summary of phase coordinates: the orbit distance of each, named, and the phase errors of
the coupled pairs (final value and RMS over the final window, for the verdict)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from vddo.control import logs
from vddo.sim.windows import halves, window_rows

if TYPE_CHECKING:
    from vddo.phase.coupling import PhaseCoupling


def window_rms(t: np.ndarray, x: np.ndarray, window: float) -> float | None:
    """sqrt(mean x²) over the last ``window`` seconds; None if no computable tick."""
    w = window_rows(t, x, window)
    return float(np.sqrt(np.mean(np.square(w)))) if w.size else None


def coordinate_names(names: Sequence[str], k: int) -> list[str]:
    """The names of the k phase coordinates (``names`` where given, else "orbit i")."""
    return list(names) if len(names) == k else [f"orbit {i}" for i in range(k)]


def orbit_distances(names: Sequence[str], d: Sequence[float | None]) -> list[dict[str, Any]]:
    """[{coordinate, orbit_distance_rms}] per phase coordinate, in the orbits' order."""
    return [
        {"coordinate": n, "orbit_distance_rms": x}
        for n, x in zip(coordinate_names(names, len(d)), d, strict=True)
    ]


def worst_label(names: Sequence[str], d: Sequence[float | None]) -> str:
    """ " of <coordinate>" naming the farthest of several coordinates, "" for one (or none
    known)."""
    if len(d) < 2 or any(x is None for x in d):
        return ""
    return f" of {coordinate_names(names, len(d))[int(np.argmax(np.asarray(d, float)))]}"


def phase_pairs(
    t: np.ndarray,
    L: dict[str, np.ndarray],
    coupling: PhaseCoupling,
    names: Sequence[str],
    window: float,
) -> tuple[list[dict[str, Any]], float | None, tuple[float | None, float | None]]:
    """(one entry per coupled pair, the largest RMS phase error over the final window, and that
    over the window's two halves). An entry: the pair's indices and coordinates, its offset Δ,
    the final phase difference wrap(φ_j − φ_i) and the RMS and largest |wrap(φ_j − φ_i − Δ)|
    over the window [rad] (None where no tick was computable)."""
    K, p = len(t), len(coupling.pairs)
    nm = coordinate_names(names, coupling.k)
    err = L[logs.PHASE_ERROR].reshape(K, p) if logs.PHASE_ERROR in L else np.full((K, p), np.nan)
    dif = L.get(logs.PHASE_DIFFERENCE)
    dif = dif.reshape(K, p) if dif is not None else np.full((K, p), np.nan)
    entries, rms, parts = [], [], []
    for q, (i, j) in enumerate(coupling.pairs):
        finite = dif[np.isfinite(dif[:, q]), q]
        e = window_rows(t, err[:, q], window)
        rms.append(window_rms(t, err[:, q], window))
        parts.append(halves(t, err[:, q], window, window_rms))
        entries.append(
            {
                "pair": [i, j],
                "coordinates": [nm[i], nm[j]],
                "phase_offset": float(coupling.phase_offset[q]),
                "phase_difference_final": float(finite[-1]) if finite.size else None,
                "phase_error_rms": rms[-1],
                "phase_error_max": float(np.max(np.abs(e))) if e.size else None,
            }
        )

    def worst(xs: Sequence[float | None]) -> float | None:
        return None if any(x is None for x in xs) else max(xs)  # type: ignore[type-var]

    return entries, worst(rms), (worst([h[0] for h in parts]), worst([h[1] for h in parts]))
