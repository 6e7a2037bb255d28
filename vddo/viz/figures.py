"""Matplotlib figures of a run: phase portrait with the desired orbit, ξ(t), H̃(t), constraint
error, torques. Headless (Agg); every writer returns the paths it wrote.

Each figure explains itself: its title names the scenario and the run's verdict (with the number
the verdict rests on), every curve of a panel is named in its legend (the orbit's coordinate,
the constraint row, the joint) with its unit, and the desired orbit is labelled with its kind.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")  # for the callers' own pyplot figures (save_figure takes them too)
import numpy as np
from matplotlib import ticker
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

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


def write_figures(data: dict, out: Path, split: bool = False) -> list[Path]:
    """Write the figures of :func:`figure_data`'s ``data`` into ``out``; return their paths
    (what a :class:`vddo.viz.drawer.Drawer` process runs: ``data`` is arrays and strings).
    ``split``: each figure but the last drawn by a process forked from this one meanwhile
    (:class:`vddo.viz.drawer.Forked`, where it can be: else one after the other, the same
    files), which a drawing process asks for: matplotlib is imported by then."""
    from vddo.viz.drawer import Forked

    out.mkdir(parents=True, exist_ok=True)
    makers = _makers(data)
    if not (split and len(makers) > 1 and Forked.available()):
        return [_write(data, out, name, make) for name, make in makers]
    others: list[Forked] = []
    try:
        for name, make in makers[:-1]:
            others.append(Forked(_write, data, out, name, make))
    except OSError:  # no process to be had (a limit reached): one after the other
        for o in others:
            o.kill()
        return [_write(data, out, name, make) for name, make in makers]
    try:
        last = _write(data, out, *makers[-1])
    except BaseException:
        for o in others:
            o.kill()
        raise
    return [o.result() for o in others] + [last]


def _write(data: dict, out: Path, name: str, make) -> Path:
    return save_figure(make(data), out / f"{name}.png", tight=True)


def run_figure_objects(
    tr: Trajectory, orbits=(), coords=(), holds=(), scenario=None, summary=None
) -> list[tuple[str, object]]:
    """(name, matplotlib figure) of each standard figure of a run (the caller closes them):
    ``phase_portrait`` where the run has phase orbits, ``time_series`` always."""
    from vddo.viz.figure_data import figure_data

    return figure_objects(figure_data(tr, orbits, coords, holds, scenario, summary))


def figure_objects(data: dict) -> list[tuple[str, object]]:
    """(name, matplotlib figure) of each figure of :func:`figure_data`'s ``data`` (the caller
    closes them): ``phase_portrait`` where the run has phase orbits, ``time_series`` always."""
    return [(name, make(data)) for name, make in _makers(data)]


def _makers(data: dict) -> list:
    return [(n, make) for n, make in FIGURES if n != "phase_portrait" or data.get("portraits")]


def phase_portrait(data: dict) -> Figure:
    """The closed loop over the desired orbit in each orbit's normalised plane (θ̄, ω̄)."""
    head = data["head"]
    k = len(data["portraits"])
    wide = 5.0 * k
    extra = max(0.0, 1.05 * _text_width(head, 10) + 0.3 - wide)  # a title wider than that
    fig = _figure((wide + extra, 4.9))
    axes = fig.subplots(1, k, squeeze=False)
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
    return fig


def time_series(data: dict) -> Figure:
    """One panel per row of ``data["rows"]`` over t [s], shared time axis, legends beside."""
    head, t, holds = data["head"], data["t"], data["holds"]
    rows = data["rows"]
    cols = max(-(-len(r[2]) // LEGEND_ROWS) for r in rows)  # legend columns beside the axes
    fig = _figure((7.5 + 2.4 * cols, 2.4 * len(rows) + 0.4))
    axes = fig.subplots(len(rows), 1, sharex=True, squeeze=False)
    for (label, logy, names, y), ax in zip(rows, axes[:, 0], strict=True):
        if y.shape[1] > 10:  # many curves: a colour cycle that does not repeat after 10
            turbo = matplotlib.colormaps["turbo"]
            ax.set_prop_cycle(color=turbo(np.linspace(0.05, 0.95, y.shape[1])))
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
    return fig


FIGURES = (("phase_portrait", phase_portrait), ("time_series", time_series))
"""(name, builder) of a run's figures, in the order they are drawn and returned."""


def _figure(size: tuple[float, float]) -> Figure:
    """A figure of ``size`` inches on an Agg canvas, outside pyplot: this module does not
    import pyplot (a sixth of matplotlib's import, paid by every drawing process), and the
    caller has nothing to close (it goes with its last reference)."""
    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig


def _close(fig) -> None:
    """``plt.close(fig)`` where pyplot is imported (a caller's pyplot figure), else nothing:
    a figure is only pyplot's if pyplot made it."""
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close(fig)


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
    half the cost of a figure. Where something may be drawn beyond the canvas, matplotlib's
    own."""
    tmp = path.with_name(path.stem + ".tmp.png")
    if not (tight and _save_cropped(fig, tmp, dpi)):
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight" if tight else None)
    _close(fig)
    tmp.replace(path)
    return path


def ink_box(rgba: np.ndarray) -> tuple[int, int, int, int] | None:
    """(first row, last row, first column, last column) of the pixels of ``rgba`` (H×W×4
    uint8) that differ from its corner pixel (the background), or None where there are none."""
    px = np.ascontiguousarray(rgba).view(np.uint32)[..., 0]  # one word per pixel
    ink = px != px[0, 0]
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    if not len(rows):
        return None
    return int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1])


def _save_cropped(fig, path: Path, dpi: int, pad: float = 0.1) -> bool:
    """Draw ``fig`` once at ``dpi`` and write what is drawn, padded by ``pad`` inches
    (matplotlib's default) within the canvas, as a PNG; False (nothing written) where the
    drawing reaches the canvas' edge (it may go on beyond it), is empty, or the canvas is not
    Agg's. What is drawn is read from the pixels (:func:`ink_box`), not from the artists'
    boxes: ``get_tightbbox`` lays the ticks out again, a seventh of a run's figures. The box
    is then the ink's, a few pixels inside matplotlib's (which counts a text's whole line
    height and a frameless legend's padding)."""
    from PIL import Image

    canvas = fig.canvas
    if not hasattr(canvas, "buffer_rgba"):
        return False
    fig.set_dpi(dpi)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    H, W = rgba.shape[:2]
    box = ink_box(rgba)
    if box is None or box[0] == 0 or box[2] == 0 or box[1] == H - 1 or box[3] == W - 1:
        return False
    p = int(round(pad * dpi))
    r0, r1, c0, c1 = box
    # zlib level 3, not PIL's 6: the same pixels, files 4 % larger, a third less time
    cut = Image.fromarray(rgba[max(r0 - p, 0) : r1 + p + 1, max(c0 - p, 0) : c1 + p + 1])
    cut.save(path, format="png", dpi=(dpi, dpi), compress_level=3)
    return True
