"""What a run's motion says by itself, beyond the error criteria: how far the joints travelled
(a state running away without a NaN) and a tick-rate oscillation (a sampled loop beyond its
zero-order-hold limit)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def joint_travel(tr, model) -> float | None:
    """max over the run and the joints of |q_k ⊖ q_0| [m or rad] (None for an empty run)."""
    Q = np.asarray(tr.q)
    if len(Q) < 2 or not np.isfinite(Q).any():
        return None
    if model.nq == model.nv:
        return float(np.nanmax(np.abs(Q - Q[0])))
    return float(
        max(np.abs(pin.difference(model, Q[0], q)).max() for q in Q[:: max(1, len(Q) // 200)])
    )


def tick_oscillation(tr, window: float = 2.0) -> dict | None:
    """A period-2ΔT oscillation over the final window: some joint's v alternates sign about its
    mean at nearly every tick and that alternation is most of its motion (the signature of a
    sampled loop beyond its zero-order-hold limit). ``{"joint": index, "amplitude": rad/s}`` or
    None."""
    t, V = np.asarray(tr.t), np.asarray(tr.v)
    if len(V) < 8:
        return None
    Vw = V[t >= t[-1] - window - 0.5 * (t[1] - t[0])]
    Vw = Vw[np.isfinite(Vw).all(axis=1)]
    if len(Vw) < 8:
        return None
    dV = np.diff(Vw, axis=0)
    alt = np.mean(dV[1:] * dV[:-1] < 0, axis=0)  # fraction of ticks where the step reverses
    sign = (-1.0) ** np.arange(len(Vw))
    nyq = np.abs((sign[:, None] * (Vw - Vw.mean(axis=0))).mean(axis=0))  # Nyquist amplitude
    rms = np.sqrt(np.mean((Vw - Vw.mean(axis=0)) ** 2, axis=0))
    bad = (alt > 0.9) & (nyq > 0.5 * rms) & (nyq > 1e-3)
    if not bad.any():
        return None
    j = int(np.argmax(np.where(bad, nyq, -1.0)))
    return {"joint": j, "amplitude": float(nyq[j])}
