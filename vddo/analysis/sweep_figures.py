"""The figures of a sweep: a verdict map and a final-error map for one or two varied keys (the
basin of attraction when they are initial states), parallel coordinates for three or more."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

VERDICT_COLORS = {
    "converged": "#2ca02c",
    "not_converged": "#ff7f0e",
    "unresolved": "#9467bd",
    "diverged": "#d62728",
    "incomputable": "#7f7f7f",
    "error": "#000000",
}


def _num(r, k) -> float:
    try:
        return float(r[k])
    except (TypeError, ValueError, KeyError):
        return float("nan")


def _axis(rows, k) -> tuple[np.ndarray, list[str] | None]:
    """A key's values as numbers; a key of non-numbers (a varied table, a name) as category
    codes 0, 1, … with their labels."""
    x = np.array([_num(r, k) for r in rows])
    if not np.isnan(x).all():
        return x, None
    labels = sorted({_label(r.get(k)) for r in rows})
    return np.array([labels.index(_label(r.get(k))) for r in rows], float), labels


def _label(v) -> str:
    """A category's label: a table as k=v pairs (as read back from results.csv too)."""
    if isinstance(v, str) and v.startswith("{"):
        try:
            v = json.loads(v)
        except ValueError:
            pass
    if isinstance(v, dict):
        return ", ".join(f"{k}={_label(x)}" for k, x in v.items())
    return str(v)


def _short(label: str, n: int = 28) -> str:
    return label if len(label) <= n else label[: n - 1] + "…"


def _final_error(rows) -> tuple[np.ndarray, str]:
    err = np.array([_num(r, "orbit_distance_rms") for r in rows])
    if np.isnan(err).all():
        return np.array([_num(r, "constraint_error_final") for r in rows]), "constraint error"
    return err, "orbit distance"


def heading(rows: list[dict], name: str = "") -> str:
    """ "<scenario>: N points — a converged, b diverged, …" (what was swept and how it went)."""
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["verdict"]] = counts.get(r["verdict"], 0) + 1
    told = ", ".join(f"{n} {v}" for v, n in sorted(counts.items(), key=lambda kv: -kv[1]))
    return f"{name + ': ' if name else ''}{len(rows)} points — {told}"


def figures(rows: list[dict], keys: list[str], out: Path, name: str = "") -> list[Path]:
    """One or two varied keys: the verdict map and the final error map (the basin of
    attraction when the keys are initial states); three or more: parallel coordinates of the
    keys and the final error, one line per point coloured by its verdict. Titled with the
    scenario's ``name`` and the verdicts' counts (:func:`heading`)."""
    if not rows or not keys:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vddo.viz.figures import _margins, save_figure

    if len(keys) > 2:
        fig = _parallel(plt, rows, keys)
        fig.suptitle(heading(rows, name), fontsize=10)
        fig.tight_layout()
        return [save_figure(fig, out / "sweep_parallel.png")]
    x, xl = _axis(rows, keys[0])
    y, yl = _axis(rows, keys[1]) if len(keys) == 2 else (np.zeros(len(rows)), None)
    err, what = _final_error(rows)
    colors = [VERDICT_COLORS.get(r["verdict"], "#17becf") for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4))
    if len(keys) == 1:  # the error against the key, the verdict as its marker colour
        y = np.log10(np.maximum(err, 1e-16))
    # at least half a decade of the error shown: errors equal to round-off look equal (not an
    # axis of 1e-13 steps under an offset)
    logs = np.log10(np.maximum(err, 1e-16))
    lo, hi = (float(f(logs)) for f in (np.nanmin, np.nanmax)) if np.isfinite(logs).any() else (0, 0)
    pad = max(0.0, 0.25 - (hi - lo) / 2)
    span = (lo - pad, hi + pad)
    axes[0].scatter(x, y, c=colors, s=max(4, 2500 / max(1, len(rows))), marker="s")
    for v, c in VERDICT_COLORS.items():
        if any(r["verdict"] == v for r in rows):
            axes[0].plot([], [], "s", color=c, label=v)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[0].set_title("verdict of each point", fontsize=9)
    sc = axes[1].scatter(
        x,
        y,
        c=np.log10(np.maximum(err, 1e-16)),  # (with one key, also its height)
        s=max(4, 2500 / max(1, len(rows))),
        marker="s",
        cmap="viridis",
        vmin=span[0],
        vmax=span[1],
    )
    # the orbit distance is measured in the normalised phase plane (θ̄, ω̄)
    unit = "[1, normalised]" if what == "orbit distance" else "[m or rad]"
    bar = fig.colorbar(sc, ax=axes[1], label=f"log10 final {what} {unit}")
    bar.formatter.set_useOffset(False)
    bar.update_ticks()
    axes[1].set_title(f"final {what} of each point", fontsize=9)
    for ax in axes:
        ax.set_xlabel(keys[0])
        ax.set_ylabel(keys[1] if len(keys) == 2 else f"log10 final {what}")
        if xl is not None:
            ax.set_xticks(range(len(xl)), [_short(t) for t in xl], rotation=20, fontsize=7)
        if yl is not None:
            ax.set_yticks(range(len(yl)), [_short(t) for t in yl], fontsize=7)
        ax.grid(alpha=0.3)
        few = len(set(np.asarray(x).tolist())) <= 3  # a few wide markers: room for them
        ax.margins(x=0.25 if few else 0.08, y=0.08)
        if len(keys) == 1:
            ax.set_ylim(span[0] - 0.08 * (span[1] - span[0]), span[1] + 0.08 * (span[1] - span[0]))
            ax.yaxis.get_major_formatter().set_useOffset(False)
    fig.suptitle(heading(rows, name), fontsize=10)
    # margins in inches and the canvas cropped to what is drawn, as a run's figures are: no
    # tight_layout pass (a third of this figure's cost)
    _margins(fig, left=0.9, right=0.3, bottom=0.6, wspace=0.3)
    return [save_figure(fig, out / "sweep_map.png", tight=True)]


def _parallel(plt, rows, keys):
    err, what = _final_error(rows)
    cols = [_axis(rows, k) for k in keys]
    with np.errstate(divide="ignore", invalid="ignore"):
        cols.append((np.log10(np.maximum(err, 1e-16)), None))
    names = [*keys, f"log10 final {what}"]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.9 * len(names)), 4.6))
    span = []
    Z = np.full((len(rows), len(cols)), np.nan)
    for j, (v, _) in enumerate(cols):
        lo, hi = np.nanmin(v), np.nanmax(v)
        lo, hi = (lo - 0.5, hi + 0.5) if not hi > lo else (lo, hi)
        span.append((lo, hi))
        Z[:, j] = (v - lo) / (hi - lo)
    xs = np.arange(len(cols))
    for r, z in zip(rows, Z, strict=True):
        ax.plot(xs, z, color=VERDICT_COLORS.get(r["verdict"], "#17becf"), lw=0.8, alpha=0.6)
    for j, ((lo, hi), (_, labels)) in enumerate(zip(span, cols, strict=True)):
        ax.axvline(j, color="k", lw=0.8)
        if labels is None:
            ax.text(j, -0.06, f"{lo:.3g}", ha="center", va="top", fontsize=7)
            ax.text(j, 1.03, f"{hi:.3g}", ha="center", va="bottom", fontsize=7)
        else:
            for c, t in enumerate(labels):
                ax.text(j + 0.03, (c - lo) / (hi - lo), _short(t, 18), fontsize=6, va="center")
    for v, c in VERDICT_COLORS.items():
        if any(r["verdict"] == v for r in rows):
            ax.plot([], [], color=c, label=v)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_xticks(xs, names, fontsize=8)
    ax.set_yticks([])
    ax.set_ylim(-0.12, 1.1)
    ax.set_title(f"{len(rows)} points, one line each (axes scaled to their range)", fontsize=9)
    fig.tight_layout()
    return fig
