"""Matplotlib figures of a run: phase portrait with the desired orbit, ξ(t), H̃(t), constraint
error, torques. Headless (Agg); every writer returns the paths it wrote.

Each figure explains itself: its title names the scenario and the run's verdict (with the number
the verdict rests on), every curve of a panel is named in its legend (the orbit's coordinate,
the constraint row, the joint) with its unit, and the desired orbit is labelled with its kind.
"""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import ticker

from vddo.control import logs
from vddo.phase.orbits import Orbit
from vddo.sim.trajectory import Trajectory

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


def title(tr: Trajectory, summary: dict | None = None, scenario=None) -> str:
    """ "<scenario>: <verdict> (<the number it rests on>)" — what the run is and how it went."""
    name = getattr(scenario, "name", None) or tr.meta.get("scenario") or "run"
    if not summary:
        return str(name)
    verdict = str(summary.get("verdict", "?"))
    facts = []
    for key, what, unit in (
        ("orbit_distance_rms", "orbit distance rms", ""),
        ("energy_error_relative", "energy error", " (relative)"),
        ("constraint_error_final", "final constraint error", ""),
    ):
        v = summary.get(key)
        if isinstance(v, (int, float)):
            facts.append(f"{what} {v:.2g}{unit}")
    return f"{name}: {verdict}" + (f" — {', '.join(facts[:2])}" if facts else "")


def constraint_rows(scenario=None, summary: dict | None = None, m: int = 0):
    """(name, unit) of each constraint row: the scenario's terms, else the summary's rows,
    else "row i" without a unit."""
    cmap = getattr(scenario, "cmap", None)
    if cmap is not None:
        rows = []
        for t in cmap.terms:
            names = [t.name] if t.dim == 1 else [f"{t.name}[{i}]" for i in range(t.dim)]
            rows += [(n, t.unit, t) for n in names]
        if len(rows) == m:
            return _distinct(rows)
    rows = [
        (r.get("row", f"row {i}"), r.get("unit", ""))
        for i, r in enumerate((summary or {}).get("constraint_errors") or [])
    ]
    return rows if len(rows) == m else [(f"row {i}", "") for i in range(m)]


def _distinct(rows):
    """Rows that share a name (three planar angles of one frame) told apart: a planar angle by
    its world axis and frame axis, anything else by its number."""
    seen = [n for n, _, _ in rows]
    out = []
    for i, (n, u, t) in enumerate(rows):
        if seen.count(n) > 1:
            ia, ib = getattr(t, "_ia", None), getattr(t, "_ib", None)
            extra = (
                f"about {'xyz'[ia]}, of {'xyz'[ib]}" if ia is not None and ib is not None else ""
            )
            n = f"{n} ({extra or f'row {i}'})"
        out.append((n, u))
    return out


def joint_columns(scenario=None, n: int = 0):
    """(joint name, torque unit) of each velocity index: N·m for a rotation, N for a slide."""
    robot = getattr(scenario, "robot", None)
    if robot is None or robot.nv != n:
        return [(f"τ{i}", "") for i in range(n)]
    m = robot.model
    out = []
    for i in range(n):
        name = robot.joint_of_v(i)
        kind = m.joints[m.getJointId(name)].shortname() if m.existJointName(name) else ""
        out.append((name, "N" if "Prismatic" in kind else "N·m"))
    return out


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
    out.mkdir(parents=True, exist_ok=True)
    figs = run_figure_objects(tr, orbits, coords, holds, scenario, summary)
    return [save_figure(fig, out / f"{name}.png", tight=True) for name, fig in figs]


def run_figure_objects(
    tr: Trajectory, orbits=(), coords=(), holds=(), scenario=None, summary=None
) -> list[tuple[str, object]]:
    """(name, matplotlib figure) of each standard figure of a run (the caller closes them):
    ``phase_portrait`` where the run has phase orbits, ``time_series`` always."""
    t = tr.t_ticks
    head = title(tr, summary, scenario)
    paths = []
    if orbits and logs.S in tr.logs:
        S = tr.logs[logs.S].reshape(len(t), -1)
        Sd = tr.logs[logs.S_DOT].reshape(len(t), -1)
        wide = 5.0 * len(orbits)
        extra = max(0.0, 1.05 * _text_width(head, 10) + 0.3 - wide)  # a title wider than that
        fig, axes = plt.subplots(1, len(orbits), figsize=(wide + extra, 4.9), squeeze=False)
        for i, (orb, ax) in enumerate(zip(orbits, axes[0], strict=True)):
            coord = coords[i] if i < len(coords) else f"orbit {i}"
            n = orb.norm
            tb, wb = n.theta_bar(S[:, i]), n.omega_bar(Sd[:, i])
            ax.plot(tb, wb, color="tab:red", lw=0.8, zorder=2, label="closed loop")
            ax.plot(tb[0], wb[0], "o", color="tab:red", ms=4, zorder=3, label="start")
            for k, c in enumerate(orb.curve_bar()):
                ax.plot(
                    c[:, 0],
                    c[:, 1],
                    color="0.75",  # under the closed loop, which it would hide once converged
                    lw=3.0,
                    zorder=1,
                    label=f"desired orbit ({orb.name})" if k == 0 else None,
                )
            sign = "-" if n.theta_c >= 0 else "+"  # not "θ − −0.0183" (TALOS's shoulder)
            ax.set_xlabel(
                rf"$\bar\theta = {n.alpha_theta:.4g}\,(\theta {sign} {abs(n.theta_c):.4g})$"
            )
            ax.set_ylabel(rf"$\bar\omega = {n.alpha_omega:g}\,\dot\theta$")
            ax.set_title(f"phase portrait of θ = {coord}", fontsize=9)
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="upper right")
        fig.suptitle(head, fontsize=10)
        _margins(fig, left=0.8 + extra / 2, right=0.2 + extra / 2, bottom=0.6, wspace=0.35)
        paths.append(("phase_portrait", fig))
    rows = []  # (log key, axis label, log scale, curve names)
    if logs.XI in tr.logs:
        k = tr.logs[logs.XI].reshape(len(t), -1).shape[1]
        names = [(coords[i] if i < len(coords) else f"orbit {i}", "") for i in range(k)]
        rows.append((logs.XI, r"orbit error $|\xi|$ [1]", True, names))
    if logs.H_TILDE in tr.logs:
        rows.append((logs.H_TILDE, r"$|\tilde H| = |H - H_d|$ [J]", True, [(r"$H - H_d$", "J")]))
    if logs.X in tr.logs:
        m = tr.logs[logs.X].reshape(len(t), -1).shape[1]
        rows.append(
            (logs.X, "constraint error $|x_i|$", True, constraint_rows(scenario, summary, m))
        )
    n_tau = tr.tau.shape[1] if tr.tau.ndim == 2 else 1
    rows.append(("tau", r"joint torque $\tau$", False, joint_columns(scenario, n_tau)))
    cols = max(-(-len(r[3]) // LEGEND_ROWS) for r in rows)  # legend columns beside the axes
    fig, axes = plt.subplots(
        len(rows),
        1,
        figsize=(7.5 + 2.4 * cols, 2.4 * len(rows) + 0.4),
        sharex=True,
        squeeze=False,
    )
    for (key, label, logy, names), ax in zip(rows, axes[:, 0], strict=True):
        y = (tr.tau if key == "tau" else tr.logs[key]).reshape(len(t), -1)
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
                ax.set_ylim(bottom=max(float(pos.min()), 1e-10 * float(pos.max())) / 2)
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
    Image.fromarray(rgba[max(y0, 0) : y1, max(x0, 0) : x1]).save(path, format="png", dpi=(dpi, dpi))
    return True
