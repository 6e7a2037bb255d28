"""A run's folder as one object: :func:`load_run` reads what ``vddo run`` wrote.

It lives in the simulation layer beside :class:`~vddo.sim.Trajectory`, not in viz, because it
only reads files: the trajectory, the summary (JSON), the figures (PNG) and the recorded page
(HTML) are already made, so opening a run in a notebook imports neither matplotlib nor meshcat,
and it shows itself with the same functions as a loaded Trajectory (:mod:`vddo.sim.display`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vddo.exceptions import ConfigError
from vddo.sim import display
from vddo.sim.trajectory import Trajectory

TRAJECTORY = "trajectory.npz"


@dataclass
class RunFolder:
    """What one ``vddo run`` wrote into ``folder``.

    ``trajectory``: the run (t, q, v, τ, logs; :class:`~vddo.sim.Trajectory`); ``summary``: its
    summary.json (the verdict and the metrics, a dict; None where absent); ``figures``: its PNG
    figures; ``page``: the recorded meshcat page (None with ``--no-record``); ``embed``: how a
    notebook shows the page (True: inside the output, False: linked by a relative path, None:
    inside up to :data:`vddo.sim.display.EMBED_MAX` bytes; see :mod:`vddo.sim.display`).

    In Jupyter it shows itself: the verdict and the main numbers, the page in an iframe (it plays
    the run) and the figures.
    """

    folder: Path
    trajectory: Trajectory
    summary: dict[str, Any] | None = None
    figures: list[Path] = field(default_factory=list)
    page: Path | None = None
    embed: bool | None = None

    @property
    def verdict(self) -> str | None:
        """The summary's verdict ("converged", "not_converged", "diverged" …), None without one."""
        v = (self.summary or {}).get("verdict")
        return v if isinstance(v, str) else None

    def __repr__(self) -> str:
        return (
            f"RunFolder({str(self.folder)!r}: verdict {self.verdict}, "
            f"{len(self.figures)} figure(s), page {'yes' if self.page else 'no'})"
        )

    def _repr_mimebundle_(self, include: Any = None, exclude: Any = None) -> dict[str, str]:
        """The notebook's view: text, HTML (verdict, page, figures) and the first figure."""
        title = f"{self.folder.name}: {self.trajectory.describe()}"
        return display.bundle(title, repr(self), self.summary, self.page, self.figures, self.embed)


def load_run(folder: str | Path, embed: bool | None = None) -> RunFolder:
    """The run ``vddo run`` wrote into ``folder`` (or the folder of a ``trajectory.npz``):
    its trajectory, summary, figures and recorded page (:class:`RunFolder`), which a Jupyter
    notebook shows as the verdict, the page playing the run in an iframe, and the figures.
    ``embed``: the page inside the notebook's output (True), linked by a path relative to the
    working folder (False), or inside up to :data:`vddo.sim.display.EMBED_MAX` bytes (None).

    Raises:
        ConfigError: ``folder`` holds no readable trajectory.npz.
    """
    p = Path(folder)
    npz = p if p.suffix == ".npz" and p.is_file() else p / TRAJECTORY
    if not npz.is_file():
        raise ConfigError(
            f"{str(folder)!r} holds no {TRAJECTORY}: give a folder vddo run wrote",
            value=str(folder),
        )
    tr = Trajectory.load(npz)
    page, figures = display.run_files(npz)
    return RunFolder(
        folder=npz.parent.resolve(),
        trajectory=tr,
        summary=display.read_summary(npz.parent),
        figures=figures,
        page=page,
        embed=embed,
    )
