"""Statistics over the final window of a run: the samples it holds, the largest and the mean
|x| over it, and a statistic over its two halves (the settling test of the verdict)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def final_window(t: np.ndarray, window: float) -> np.ndarray:
    """Boolean mask of the samples with t ≥ t_end − window (with a half-tick tolerance)."""
    t = np.asarray(t)
    dt = t[1] - t[0] if t.size > 1 else 0.0
    return t >= t[-1] - window - 0.5 * dt


def window_rows(t: np.ndarray, x: np.ndarray, window: float) -> np.ndarray:
    """The finite rows of x (K or K×m) in the final window (rows with any NaN dropped)."""
    if len(t) == 0:
        return np.empty((0,))
    x = np.asarray(x, float)
    xw = x[final_window(t, window)]
    rows = xw.reshape(len(xw), -1)
    return xw[np.isfinite(rows).all(axis=1)]


def window_max_abs(t: np.ndarray, x: np.ndarray, window: float) -> float | None:
    """max |x| over the last ``window`` seconds (x is K or K×m); None if no computable tick."""
    w = window_rows(t, x, window)
    return float(np.max(np.abs(w))) if w.size else None


def window_mean_abs(t: np.ndarray, x: np.ndarray, window: float) -> float | None:
    w = window_rows(t, x, window)
    return float(np.mean(np.abs(w))) if w.size else None


def halves(
    t: np.ndarray,
    x: np.ndarray,
    window: float,
    stat: Callable[[np.ndarray, np.ndarray, float], float | None],
) -> tuple[float | None, float | None]:
    """``stat`` (window_max_abs or window_mean_abs) over the first and the second half of the
    final window."""
    t = np.asarray(t)
    if not len(t):
        return None, None
    cut = int(np.searchsorted(t, t[-1] - 0.5 * window - 1e-9))
    return stat(t[:cut], x[:cut], 0.5 * window), stat(t, x, 0.5 * window)
