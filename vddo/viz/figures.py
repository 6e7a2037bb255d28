"""Matplotlib figures of a run: phase portrait with the desired orbit, ξ(t), H̃(t), constraint
error, torques. Headless (Agg); every writer returns the paths it wrote."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vddo.control import logs
from vddo.phase.orbits import Orbit
from vddo.sim.trajectory import Trajectory


def _shade_holds(ax, holds):
    for t0, t1 in holds:
        ax.axvspan(t0, t1, color="0.85", zorder=0)


def run_figures(
    tr: Trajectory, out: Path, orbits: list[Orbit] = (), coords: list[str] = (), holds=()
) -> list[Path]:
    """Write the standard figures of a run into ``out``; return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    t = tr.t_ticks
    paths = []
    if orbits and logs.S in tr.logs:
        S = tr.logs[logs.S].reshape(len(t), -1)
        Sd = tr.logs[logs.S_DOT].reshape(len(t), -1)
        fig, axes = plt.subplots(1, len(orbits), figsize=(5 * len(orbits), 4.6), squeeze=False)
        for i, (orb, ax) in enumerate(zip(orbits, axes[0], strict=True)):
            tb, wb = orb.norm.theta_bar(S[:, i]), orb.norm.omega_bar(Sd[:, i])
            ax.plot(tb, wb, color="tab:red", lw=0.8, label="closed loop")
            ax.plot(tb[0], wb[0], "o", color="tab:red", ms=4)
            for k, c in enumerate(orb.curve_bar()):
                ax.plot(c[:, 0], c[:, 1], "k", lw=1.4, label="desired orbit" if k == 0 else None)
            ax.set_xlabel(r"$\bar\theta$")
            ax.set_ylabel(r"$\bar\omega$")
            ax.set_title(f"phase portrait: {coords[i] if i < len(coords) else ''}", fontsize=9)
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="upper right")
        fig.tight_layout()
        paths.append(save_figure(fig, out / "phase_portrait.png"))
    rows = []
    if logs.XI in tr.logs:
        rows.append((logs.XI, r"$|\xi|$", True))
    if logs.H_TILDE in tr.logs:
        rows.append((logs.H_TILDE, r"$|\tilde H|$ [J]", True))
    if logs.X in tr.logs:
        rows.append((logs.X, r"$|x|$ (constraint)", True))
    rows.append(("tau", r"$\tau$ [N·m]", False))
    fig, axes = plt.subplots(len(rows), 1, figsize=(8, 2.3 * len(rows)), sharex=True, squeeze=False)
    for (key, label, logy), ax in zip(rows, axes[:, 0], strict=True):
        y = tr.tau if key == "tau" else tr.logs[key].reshape(len(t), -1)
        if logy:
            mag = np.abs(y)
            ax.semilogy(t, np.maximum(mag, 1e-16), lw=0.8)
        else:
            ax.plot(t, y, lw=0.8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        _shade_holds(ax, holds)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(tr.meta.get("scenario", ""), fontsize=10)
    fig.tight_layout()
    paths.append(save_figure(fig, out / "time_series.png"))
    return paths


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Save atomically (a temporary file renamed in place) and close the figure."""
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    tmp.replace(path)
    return path
