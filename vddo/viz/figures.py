"""Matplotlib figures of a run: phase portrait with the desired orbit, ξ(t), H̃(t), constraint
error, torques. Headless (Agg); every writer returns the paths it wrote.

Each figure explains itself: its title names the scenario and the run's verdict (with the number
the verdict rests on), every curve of a panel is named in its legend (the orbit's coordinate,
the constraint row, the joint) with its unit, and the desired orbit is labelled with its kind.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import ticker

if TYPE_CHECKING:  # (not imported: a drawing process needs neither Pinocchio nor the core)
    from vddo.phase.orbits import Orbit
    from vddo.sim.trajectory import Trajectory

MINOR_DECADES_MAX = 1e3  # a log axis spanning more than this ratio has no minor ticks
LEGEND_ROWS = 14  # legend entries per column (a 32-joint robot gets three columns)
_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


class _LogTicks(ticker.LogFormatterSciNotation):
    """Log-axis tick labels as plain text, "10⁻⁵" and "2×10⁻³", as matplotlib's mathtext
    would set them: parsing that mathtext was a third of the time series' cost."""

    def __call__(self, x, pos=None) -> str:
        s = super().__call__(x, pos)
        m = re.fullmatch(r"\$\\mathdefault\{(.*)\}\$", s)
        if not m:
            return s
        body = m.group(1).replace(r"\times", "×")
        return re.sub(r"\^\{([^}]*)\}", lambda e: e.group(1).translate(_SUPERSCRIPT), body)


def _shade_holds(ax, holds):
    for k, (t0, t1) in enumerate(holds):
        ax.axvspan(t0, t1, color="0.85", zorder=0, label="held" if k == 0 else None)


def _legend(ax, n: int) -> None:
    if n == 0:
        return
    ax.legend(
        fontsize=7 if n <= LEGEND_ROWS else 6,
        ncol=-(-n // LEGEND_ROWS),
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        borderaxespad=0.0,
        frameon=False,
    )


def _named(names) -> list[str]:
    return [f"{n} [{u}]" if u else n for n, u in names]


def run_figures(
    tr: Trajectory,
    out: Path,
    orbits: list[Orbit] = (),
    coords: list[str] = (),
    holds=(),
    scenario=None,
    summary: dict | None = None,
) -> list[Path]:
    """Write the standard figures of a run into ``out``; return their paths. ``scenario``
    (its robot's joints, its constraint terms) and ``summary`` (the verdict) name what is
    drawn; without them the curves are numbered. See :func:`run_figure_objects`."""
    from vddo.viz.figure_data import figure_data

    return write_figures(figure_data(tr, orbits, coords, holds, scenario, summary), out)


def write_figures(data: dict, out: Path) -> list[Path]:
    """Write the figures of :func:`figure_data`'s ``data`` into ``out``; return their paths
    (what a :class:`vddo.viz.drawer.Drawer` process runs: ``data`` is arrays and strings)."""
    out.mkdir(parents=True, exist_ok=True)
    figs = figure_objects(data)
    return [save_figure(fig, out / f"{name}.png", tight=True) for name, fig in figs]


def run_figure_objects(
    tr: Trajectory, orbits=(), coords=(), holds=(), scenario=None, summary=None
) -> list[tuple[str, object]]:
    """(name, matplotlib figure) of each standard figure of a run (the caller closes them):
    ``phase_portrait`` where the run has phase orbits, ``time_series`` always."""
    from vddo.viz.figure_data import figure_data

    return figure_objects(figure_data(tr, orbits, coords, holds, scenario, summary))


def figure_objects(data: dict) -> list[tuple[str, object]]:
    """(name, matplotlib figure) of each figure of :func:`figure_data`'s ``data`` (the caller
    closes them)."""
    head, t, holds = data["head"], data["t"], data["holds"]
    paths = []
    if data["portraits"]:
        k = len(data["portraits"])
        wide = 5.0 * k
        extra = max(0.0, 1.05 * _text_width(head, 10) + 0.3 - wide)  # a title wider than that
        fig, axes = plt.subplots(1, k, figsize=(wide + extra, 4.9), squeeze=False)
        for p, ax in zip(data["portraits"], axes[0], strict=True):
            tb, wb = p["tb"], p["wb"]
            ax.plot(tb, wb, color="tab:red", lw=0.8, zorder=2, label="closed loop")
            ax.plot(tb[0], wb[0], "o", color="tab:red", ms=4, zorder=3, label="start")
            for j, c in enumerate(p["curves"]):
                ax.plot(
                    c[:, 0],
                    c[:, 1],
                    color="0.75",  # under the closed loop, which it would hide once converged
                    lw=3.0,
                    zorder=1,
                    label=f"desired orbit ({p['orbit']})" if j == 0 else None,
                )
            ax.set_xlabel(p["xlabel"])
            ax.set_ylabel(p["ylabel"])
            ax.set_title(f"phase portrait of θ = {p['coord']}", fontsize=9)
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="upper right")
        fig.suptitle(head, fontsize=10)
        _margins(fig, left=0.8 + extra / 2, right=0.2 + extra / 2, bottom=0.6, wspace=0.35)
        paths.append(("phase_portrait", fig))
    rows = data["rows"]
    cols = max(-(-len(r[2]) // LEGEND_ROWS) for r in rows)  # legend columns beside the axes
    fig, axes = plt.subplots(
        len(rows),
        1,
        figsize=(7.5 + 2.4 * cols, 2.4 * len(rows) + 0.4),
        sharex=True,
        squeeze=False,
    )
    for (label, logy, names, y), ax in zip(rows, axes[:, 0], strict=True):
        if y.shape[1] > 10:  # many curves: a colour cycle that does not repeat after 10
            ax.set_prop_cycle(color=plt.cm.turbo(np.linspace(0.05, 0.95, y.shape[1])))
        labels = _named(names)
        for j in range(y.shape[1]):
            yj = np.maximum(np.abs(y[:, j]), 1e-16) if logy else y[:, j]
            (ax.semilogy if logy else ax.plot)(t, yj, lw=0.8, label=labels[j])
        if logy:  # exact zeros and round-off (a start on the orbit) would stretch it to 1e-16
            ax.yaxis.set_major_formatter(_LogTicks())
            ax.yaxis.set_minor_formatter(_LogTicks(labelOnlyBase=False))
            pos = np.abs(y[np.isfinite(y) & (y != 0)])
            if pos.size:
                bottom = max(float(pos.min()), 1e-10 * float(pos.max())) / 2
                ax.set_ylim(bottom=bottom)
                if float(pos.max()) > MINOR_DECADES_MAX * bottom:  # (an empty axis keeps them)
                    # minor ticks only where they are read: eight a decade over many decades
                    # were half of the figure's ticks and a fifth of its cost
                    ax.yaxis.set_minor_locator(ticker.NullLocator())
        ax.set_ylabel(label, fontsize=9)
        ax.grid(alpha=0.3)
        _shade_holds(ax, holds)
        _legend(ax, y.shape[1] + (1 if len(holds) else 0))
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(head, fontsize=10)
    # legends beside the axes: 2.4 in a column
    _margins(fig, left=0.9, right=0.2 + 2.4 * cols, bottom=0.6, hspace=0.12)
    paths.append(("time_series", fig))
    return paths


def _text_width(text: str, size: float) -> float:
    """Width of ``text`` at ``size`` points, in inches, from the font's outlines (no renderer:
    its measurements are kept per canvas size, so one made for this would be wasted)."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextToPath

    w, _, _ = TextToPath().get_text_width_height_descent(text, FontProperties(size=size), False)
    return w / 72.0


def _margins(fig, left: float, right: float, top: float = 0.55, bottom: float = 0.5, **kw):
    """The axes placed by margins in inches (title, labels, legends beside the axes), not by
    ``tight_layout``, whose re-layout passes cost 0.2–0.3 s of a run's figures; the saved
    canvas is then cropped to what is drawn (:func:`save_figure`)."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(
        left=left / w, right=1.0 - right / w, top=1.0 - top / h, bottom=bottom / h, **kw
    )


def save_figure(fig, path: Path, dpi: int = 110, tight: bool = False) -> Path:
    """Save atomically (a temporary file renamed in place) and close the figure; ``tight``
    crops the canvas to what is drawn, as ``bbox_inches="tight"`` does, but from one drawing:
    matplotlib's own lays everything out twice (once to measure, once at the cropped size),
    half the cost of a figure. Where something is drawn beyond the canvas, matplotlib's own."""
    tmp = path.with_name(path.stem + ".tmp.png")
    if not (tight and _save_cropped(fig, tmp, dpi)):
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight" if tight else None)
    plt.close(fig)
    tmp.replace(path)
    return path


def _save_cropped(fig, path: Path, dpi: int, pad: float = 0.1) -> bool:
    """Draw ``fig`` once at ``dpi`` and write the part inside its tight box (padded by ``pad``
    inches, matplotlib's default, within the canvas) as a PNG; False (nothing written) where
    that box leaves the canvas or the canvas is not Agg's."""
    from PIL import Image

    canvas = fig.canvas
    if not hasattr(canvas, "buffer_rgba"):
        return False
    fig.set_dpi(dpi)
    canvas.draw()
    box = fig.get_tightbbox(canvas.get_renderer())
    w, h = fig.get_size_inches()
    if box.x0 < 0 or box.y0 < 0 or box.x1 > w or box.y1 > h:
        return False
    box = box.padded(pad)  # the padding only as far as the canvas goes
    rgba = np.asarray(canvas.buffer_rgba())
    H = rgba.shape[0]
    x0, x1 = int(np.floor(box.x0 * dpi)), int(np.ceil(box.x1 * dpi))
    y0, y1 = H - int(np.ceil(box.y1 * dpi)), H - int(np.floor(box.y0 * dpi))
    # zlib level 3, not PIL's 6: the same pixels, files 4 % larger, a third less time
    cut = Image.fromarray(rgba[max(y0, 0) : y1, max(x0, 0) : x1])
    cut.save(path, format="png", dpi=(dpi, dpi), compress_level=3)
    return True
