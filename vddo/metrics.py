"""Metrics: orbit RMSE (M10), energy and constraint errors over a final window."""

from __future__ import annotations

import numpy as np


def final_window(t: np.ndarray, window: float) -> np.ndarray:
    """Boolean mask of the samples with t ≥ t_end − window (with a half-tick tolerance)."""
    t = np.asarray(t)
    dt = t[1] - t[0] if t.size > 1 else 0.0
    return t >= t[-1] - window - 0.5 * dt


def orbit_rmse_batch(t, xi, mask, window: float = 2.0) -> float:
    """Letter's M10: per trial mean of ξ² over the last ``window`` seconds, averaged over the
    trials selected by ``mask`` (columns of ``xi`` ∈ R^{(K+1)×B}), square root. NaN if none."""
    mask = np.asarray(mask, bool)
    if not mask.any():
        return float("nan")
    w = final_window(t, window)
    per_trial = np.mean(xi[w][:, mask] ** 2, axis=0)
    return float(np.sqrt(per_trial.mean()))


def orbit_rmse(t, xi, window: float = 2.0) -> float:
    """M10 for one trajectory: sqrt(mean ξ² over the last ``window`` seconds)."""
    w = final_window(t, window)
    return float(np.sqrt(np.mean(np.asarray(xi)[w] ** 2)))


def window_max_abs(t, x, window: float) -> float:
    """max |x| over the last ``window`` seconds (x is K or K×m)."""
    w = final_window(t, window)
    return float(np.max(np.abs(np.asarray(x)[w]))) if np.any(w) else float("nan")


def window_mean_abs(t, x, window: float) -> float:
    w = final_window(t, window)
    return float(np.mean(np.abs(np.asarray(x)[w])))
