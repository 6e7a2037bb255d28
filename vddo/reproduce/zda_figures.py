"""Figures like the letter's Figs. 3–8: per orbit, a phase portrait per controller and |ξ|(t).

Colours as the letter: red computable over the whole run, blue incomputable from the initial
state (a point), green became incomputable during the run; the desired orbit in black.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vddo.reproduce.zda_letter import CONTROLLERS, NORM, ORBIT_NAMES, orbits
from vddo.viz.figures import save_figure


def _colour(inc_at):
    return "tab:red" if inc_at < 0 else ("tab:blue" if inc_at == 0 else "tab:green")


def letter_figures(results, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    orb = orbits()
    for oname in ORBIT_NAMES:
        orbit = orb[oname][0]
        fig, axes = plt.subplots(2, 5, figsize=(20, 7.6))
        for j, cname in enumerate(CONTROLLERS):
            cell = results[oname][cname]
            b = cell.batch
            ax, ax2 = axes[0, j], axes[1, j]
            tb, wb = NORM.theta_bar(b.theta), NORM.omega_bar(b.omega)
            for i in range(tb.shape[1]):
                col = _colour(b.incomputable_at[i])
                ok = np.isfinite(tb[:, i])
                if b.incomputable_at[i] == 0:
                    ax.plot(tb[0, i], wb[0, i], "o", color=col, ms=5)
                else:
                    ax.plot(tb[ok, i], wb[ok, i], color=col, lw=0.7)
                # clipped to [1e-12, 1e12]: diverging VDDO trials reach 1e300, which the log
                # axis cannot transform (the axis shows up to ~1e3 anyway)
                xi_abs = np.clip(np.abs(cell.xi[ok, i]), 1e-12, 1e12)
                ax2.semilogy(b.t[ok], xi_abs, color=col, lw=0.6)
            for c in orbit.curve_bar():
                ax.plot(c[:, 0], c[:, 1], "k", lw=1.5)
            ax.set_xlim(-3, 3)
            ax.set_ylim(-3, 3)
            ax.set_aspect("equal")
            ax.set_title(f"({'abcde'[j]}) {cname}")
            ax.set_xlabel(r"$\bar\theta$")
            ax.set_ylabel(r"$\bar\omega$")
            ax.grid(alpha=0.3)
            ax2.set_xlabel("t [s]")
            ax2.set_ylabel(r"$|\xi|$")
            ax2.set_ylim(1e-8, 1e3)
            ax2.grid(alpha=0.3)
            ax2.set_title(
                f"e_W={cell.e_W:.3g}, e_WO={cell.e_WO:.3g}, inc={cell.incomputable}", fontsize=9
            )
        fig.suptitle(
            f"Masuya letter Sec. IV — {oname} (red: computable, blue: incomputable "
            "from the start, green: became incomputable, black: desired orbit)"
        )
        fig.tight_layout()
        p = out / f"zda_letter_{oname}.png"
        paths.append(save_figure(fig, p, dpi=90))
    return paths


def basin_figure(basins, out: Path) -> Path:
    """Per orbit (rows) and controller (columns): log10 of each start's sqrt(mean ξ²) over the
    last 2 s on the (θ̄₀, ω̄₀) grid; grey where the trial became incomputable."""
    orb = orbits()
    fig, axes = plt.subplots(3, 5, figsize=(15.5, 9.6), sharex=True, sharey=True)
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.6")
    im = None
    for i, oname in enumerate(ORBIT_NAMES):
        for j, cname in enumerate(CONTROLLERS):
            b, ax = basins[oname][cname], axes[i, j]
            g = b.grid
            h = 0.5 * (g[1] - g[0])
            with np.errstate(divide="ignore"):
                z = np.log10(np.maximum(b.rmse, 1e-6))
            im = ax.imshow(
                np.ma.masked_invalid(z).T,
                origin="lower",
                extent=(g[0] - h, g[-1] + h, g[0] - h, g[-1] + h),
                cmap=cmap,
                vmin=-4,
                vmax=1,
                interpolation="nearest",
            )
            for c in orb[oname][0].curve_bar():
                ax.plot(c[:, 0], c[:, 1], "w", lw=1.0)
            n_inc = int((b.incomputable_at >= 0).sum())
            ax.set_title(f"{cname} ({n_inc} incomputable)", fontsize=9)
            if i == 2:
                ax.set_xlabel(r"$\bar\theta_0$")
            if j == 0:
                ax.set_ylabel(oname + "\n" + r"$\bar\omega_0$")
    fig.colorbar(
        im, ax=axes, shrink=0.6, label=r"log10 RMS $\xi$ over the last 2 s (grey: incomputable)"
    )
    n = basins[ORBIT_NAMES[0]][CONTROLLERS[0]].grid.size
    fig.suptitle(f"Masuya letter Sec. IV from {n} × {n} starts per set (white: desired orbit)")
    return save_figure(fig, out / "zda_letter_basins.png", dpi=80)
