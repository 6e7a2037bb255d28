"""The zero-division-avoidable (ZDA) smoother (Masuya's letter, Appendix, M21–M25).

It minimises E = ½(b_k − a_k y_k)² + ½ w_F (y_k − y_{k−1})² (M23), so

    y_k = (w_F y_{k−1} + a_k b_k) / (a_k² + w_F)        (M24)

is always computable: with a_k = 1 it is the first-order low-pass filter M21 of x_k = b_k, with
a_k = 0 it holds y_{k−1}; otherwise it is M21 on x_k = b_k/a_k with weight w_F/a_k² (M25).
"""

from __future__ import annotations

import numpy as np

from vddo.exceptions import ConfigError


def zda_step(y_prev, a, b, w_F):
    """One ZDA step (M24), elementwise on arrays. w_F > 0 [units of a²]."""
    return (w_F * y_prev + a * b) / (a * a + w_F)


class ZDASmoother:
    """Stateful ZDA smoother: ``y = s.step(a, b)``.

    Args:
        w_F: weight w_F > 0 of the smoothing term.
        y0: the output before the first step (y_{−1}); scalar or array.
    """

    def __init__(self, w_F: float, y0=0.0):
        if not (np.isfinite(w_F) and w_F > 0):
            raise ConfigError(f"ZDA weight w_F must be > 0, got {w_F!r}")
        self.w_F = float(w_F)
        self.y0 = np.asarray(y0, float)
        self.reset()

    def reset(self) -> None:
        self.y = self.y0.copy()

    def step(self, a, b):
        """y_k from a_k, b_k and the stored y_{k−1}."""
        self.y = zda_step(self.y, np.asarray(a, float), np.asarray(b, float), self.w_F)
        return self.y
