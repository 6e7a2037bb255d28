"""How a run shows itself in a notebook: the files ``vddo run`` wrote, read back, not re-drawn.

Jupyter asks an object for ``_repr_mimebundle_()``: a dict of MIME type → content. A run's is
``text/plain`` (a few lines), ``text/html`` (the verdict and its numbers, the recorded page in an
``<iframe>`` and each figure as an ``<img>``), and ``image/png`` (the first figure, for a front
end that shows no HTML).

Why here, in the simulation layer, and not in viz: the display only reads files (the PNGs and
the page are already drawn), so it needs neither matplotlib nor meshcat nor Pinocchio, and
:class:`vddo.sim.Trajectory` (this layer, which may not import viz) shows its own run folder with
it; :func:`vddo.sim.run_folder.load_run` builds on the same functions.

The page goes into the iframe in one of two ways:

- ``srcdoc`` (embedded, the default up to :data:`EMBED_MAX` bytes): the page's HTML is in the
  notebook's output, so it plays wherever the output is shown — a Jupyter server, a notebook
  saved and opened elsewhere, an HTML export — at the cost of the page's size in the .ipynb.
  A front end that sanitises HTML (an untrusted notebook in JupyterLab, GitHub's preview) may
  drop any iframe; the figures stay.
- ``src``, a path relative to the kernel's working folder (Jupyter starts the kernel in the
  notebook's folder, and JupyterLab resolves a relative ``src`` of an output to its file
  server): the notebook stays small, but the page plays only where that file is served.
"""

from __future__ import annotations

import base64
import html
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vddo.outputs import read_manifest

EMBED_MAX = 20_000_000
"""Pages up to this many bytes are embedded (``srcdoc``); larger ones are linked (``src``)."""
PAGE = "recording.html"
IFRAME_HEIGHT = 480  # [px]; the width follows the output area
SHOWN = (  # the summary's numbers printed beside the verdict (vddo run, a notebook's view)
    "orbit_rmse",
    "orbit_distance_rms",
    "constraint_error_final",
    "energy_error_relative",
    "max_effort_ratio",
    "saturated_fraction",
    "joint_limit_excursion_max",
    "incomputable_ticks",
)


def summary_rows(summary: dict) -> list[tuple[str, Any]]:
    """(name, value) of the numbers a summary shows beside its verdict: :data:`SHOWN` where
    present, then, for k ≥ 2 phase coordinates, ``orbit_distance_rms[i]`` of each one and
    ``phase_error_rms[i,j]`` of each coupled pair."""
    rows: list[tuple[str, Any]] = [(k, summary[k]) for k in SHOWN if k in summary]
    per = summary.get("orbit_distances") or []
    for i, c in enumerate(per if len(per) > 1 else []):  # one coordinate: the line above
        rows.append((f"orbit_distance_rms[{i}]", c.get("orbit_distance_rms")))
    for p in summary.get("phase_pairs") or []:
        i, j = p.get("pair", ("?", "?"))
        rows.append((f"phase_error_rms[{i},{j}]", p.get("phase_error_rms")))
    return rows


def run_files(npz: Path) -> tuple[Path | None, list[Path]]:
    """(the recorded page or None, the figures) that belong with the trajectory file ``npz``:
    the files of its folder's manifest where that manifest lists ``npz`` (vddo wrote them
    together); in a folder without a manifest (copied without its hidden ``.vddo-run``), the
    page and PNGs beside a file named ``trajectory.npz``; nothing otherwise (an .npz saved
    among unrelated files)."""
    npz = Path(npz)
    folder = npz.parent
    man = read_manifest(folder)
    if man is not None and npz.name in man["files"]:
        names = sorted(man["files"])
    elif man is None and npz.name == "trajectory.npz":
        names = sorted(p.name for p in folder.iterdir())
    else:
        return None, []
    page = folder / PAGE if PAGE in names and (folder / PAGE).is_file() else None
    figures = [folder / n for n in names if n.endswith(".png") and "/" not in n]
    return page, [p for p in figures if p.is_file()]


def read_summary(folder: Path) -> dict | None:
    """The run's summary.json, or None where it is absent or not a JSON object."""
    try:
        data = json.loads((Path(folder) / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def iframe(page: Path, embed: bool | None = None, height: int = IFRAME_HEIGHT) -> str:
    """An ``<iframe>`` showing ``page``: its HTML in ``srcdoc`` where ``embed`` (None: where
    the page is at most :data:`EMBED_MAX` bytes), else ``src`` relative to the working folder."""
    page = Path(page)
    if embed is None:
        embed = page.stat().st_size <= EMBED_MAX
    style = f'style="width: 100%; height: {int(height)}px; border: 0"'
    title = f'title="{html.escape(page.name)}"'
    if embed:
        doc = html.escape(page.read_text(encoding="utf-8"), quote=True)
        return f'<iframe srcdoc="{doc}" {style} {title}></iframe>'
    rel = Path(os.path.relpath(page.resolve(), Path.cwd())).as_posix()
    return f'<iframe src="{html.escape(rel, quote=True)}" {style} {title}></iframe>'


def _png64(path: Path) -> str:
    return base64.b64encode(Path(path).read_bytes()).decode("ascii")


def figures_html(figures: list[Path]) -> str:
    """Each PNG as an ``<img>`` (a data: URL, so the notebook keeps it) with its name."""
    out = []
    for p in figures:
        name = html.escape(Path(p).stem.replace("_", " "))
        out.append(
            f'<figure style="margin: 0.5em 0"><img src="data:image/png;base64,{_png64(p)}" '
            f'alt="{name}" style="max-width: 100%"><figcaption>{name}</figcaption></figure>'
        )
    return "".join(out)


def _number(v: Any) -> str:
    return f"{v:.3e}" if isinstance(v, float) else html.escape(str(v))


def summary_html(summary: dict | None) -> str:
    """The verdict, its reasons and the main numbers of a run's summary."""
    if not summary:
        return ""
    verdict = html.escape(str(summary.get("verdict", "?")))
    reasons = "; ".join(str(r) for r in summary.get("reasons") or [])
    shown = [("sim_seconds", summary["sim_seconds"])] if "sim_seconds" in summary else []
    rows = "".join(
        f"<tr><td><code>{html.escape(k)}</code></td><td>{_number(v)}</td></tr>"
        for k, v in shown + summary_rows(summary)
    )
    why = f" — {html.escape(reasons)}" if reasons else ""
    return f"<p><b>verdict</b>: {verdict}{why}</p><table>{rows}</table>"


def bundle(
    title: str,
    text: str,
    summary: dict | None = None,
    page: Path | None = None,
    figures: Sequence[Path] = (),
    embed: bool | None = None,
) -> dict[str, str]:
    """The MIME bundle of a run: ``text/plain`` (``text``), ``text/html`` (``title``, the
    summary, the page's iframe, the figures) and ``image/png`` (the first figure, base64)."""
    parts = [f"<h4>{html.escape(title)}</h4>", summary_html(summary)]
    if page is not None:
        parts.append(iframe(page, embed))
    parts.append(figures_html(list(figures)))
    out = {"text/plain": text, "text/html": "<div>" + "".join(parts) + "</div>"}
    if figures:
        out["image/png"] = _png64(figures[0])
    return out
