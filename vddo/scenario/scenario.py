"""A validated scenario, ready to run: robot, controller, simulator, start state, and what its
summary needs."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from vddo.control.base import Controller
from vddo.control.coordinates import PhaseCoordinatesLaw
from vddo.control.nullspace import EnergyLaw
from vddo.exceptions import DivergenceError
from vddo.model import Robot
from vddo.phase.orbits import Orbit
from vddo.sim.metrics import Criteria, summarize
from vddo.sim.simulator import Simulator
from vddo.sim.trajectory import Trajectory
from vddo.task.state import ConstraintMap

if TYPE_CHECKING:
    from vddo.sim.stability import Analysis


@dataclass
class Scenario:
    """A validated scenario, ready to run."""

    name: str
    file: str
    robot: Robot
    controller: Controller
    simulator: Simulator
    q0: np.ndarray
    v0: np.ndarray
    t_final: float
    cmap: ConstraintMap | None = None
    orbits: list[Orbit] = field(default_factory=list)
    orbit_coordinates: list[str] = field(default_factory=list)
    description: str = ""
    raw: dict[str, Any] = field(default_factory=dict)
    text: str = ""
    robot_source: str = ""
    overrides: dict[str, Any] = field(default_factory=dict)
    gains: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    orbit_effort: Any = None
    """The peak effort of the ideal motion along the orbit (:class:`~vddo.scenario.orbit_effort.
    OrbitEffort`), where the build computed it."""

    def run(
        self,
        progress: bool = False,
        t_final: float | None = None,
        observer: Callable[[float, np.ndarray], None] | None = None,
        observe_every: int = 1,
        analysis: Analysis | None = None,
    ) -> Trajectory:
        """Simulate the scenario (``t_final`` overrides its length).

        Raises:
            DivergenceError: the run diverged; its ``trajectory`` (with this scenario's
                metadata) is the part simulated before.
        """
        try:
            tr = self.simulator.run(
                self.q0,
                self.v0,
                t_final or self.t_final,
                progress=progress,
                observer=observer,
                observe_every=observe_every,
                analysis=analysis,
            )
        except DivergenceError as e:
            if e.trajectory is not None:
                self._tag(e.trajectory)
            raise
        return self._tag(tr)

    def _tag(self, tr: Trajectory) -> Trajectory:
        # the full text and the resolved robot, so the run can be re-rendered from anywhere
        tr.meta.update(
            scenario=self.name,
            file=str(Path(self.file).resolve()),
            scenario_text=self.text,
            overrides=self.overrides,
            robot_source=self.robot_source,
        )
        return tr

    @property
    def H_d(self) -> float | None:
        law = getattr(self.controller, "nullspace", None)
        return law.H_d if isinstance(law, EnergyLaw) else None

    def summarize(
        self,
        tr: Trajectory,
        divergence: DivergenceError | None = None,
        criteria: Criteria | None = None,
    ) -> dict[str, Any]:
        """The run's summary and verdict (:func:`vddo.sim.metrics.summarize`)."""
        law = getattr(self.controller, "nullspace", None)
        out = summarize(
            tr,
            self.simulator.plant.robot,
            self.cmap,
            self.orbits,
            self.H_d,
            criteria,
            divergence,
            [(h.t_start, h.t_end) for h in self.simulator.plant.holds],
            self.orbit_coordinates,
            law.coupling if isinstance(law, PhaseCoordinatesLaw) else None,
        )
        if out.get("loop") == "python":
            out["loop_note"] = self.simulator.loop_note
        out["gains"] = self.gains
        out["q0"] = np.asarray(self.q0).tolist()
        return out
