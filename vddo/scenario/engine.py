"""``[simulation] engine``: which physics computes the plant's accelerations, read from the
scenario, and the simulator that carries a MuJoCo plant's contact logs into the trajectory.

``"pinocchio"`` (the default) is vddo's :class:`~vddo.plant.Plant` (``pin.aba``); ``"mujoco"`` is
:class:`~vddo.plant.mujoco_plant.MujocoPlant`: the same URDF compiled by MuJoCo, its forward
dynamics (and contacts with ``[[simulation.obstacle]]``) integrated by vddo's RK4. A MuJoCo run
is always on the Python loop (the compiled core steps Pinocchio's model).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vddo.exceptions import ConfigError, DivergenceError
from vddo.model import Robot
from vddo.plant.mujoco_model import MujocoOptions, Obstacle
from vddo.plant.mujoco_plant import MujocoPlant
from vddo.plant.plant import Plant
from vddo.scenario.table import Table, default_of, nonnegative
from vddo.sim.simulator import Simulator
from vddo.sim.trajectory import Trajectory

ENGINES = ("pinocchio", "mujoco")


@dataclass
class Engine:
    """[simulation] engine and, for MuJoCo, its options (what :func:`plant` builds from)."""

    kind: str = "pinocchio"
    options: MujocoOptions = field(default_factory=MujocoOptions)
    table: Table | None = None  # [simulation], to name the key in a refusal


def read(st: Table, robot: Robot, notes: list[str]) -> Engine:
    """``engine``, ``[simulation.mujoco]`` and ``[[simulation.obstacle]]`` of [simulation]."""
    kind = st.get("engine", str, default="pinocchio", choices=ENGINES)
    mt = st.table("mujoco", default={})
    n, per = robot.nv, f"a number, or one per joint: nv = {robot.nv}"
    M = MujocoOptions

    def joints(key):
        d = default_of(M, key)
        return mt.get(key, "num_or_vector", default=d, check=nonnegative, size=n, per=per)

    opts = MujocoOptions(joints("armature"), joints("damping"), joints("frictionloss"))
    mt.done()
    opts.obstacles = [_obstacle(t) for t in st.tables("obstacle")]
    if kind == "pinocchio" and (opts.own_modelling or opts.obstacles):
        notes.append(
            "engine = 'pinocchio': [simulation.mujoco] and [[simulation.obstacle]] apply to "
            "engine = 'mujoco' only; this run has neither MuJoCo's joint modelling nor obstacles"
        )
    return Engine(kind, opts, st)


def _unit(t: Table, key: str, default):
    per = "x, y, z, w" if len(default) == 4 else "x, y, z"
    x = t.get(key, "vector", default=default, size=len(default), per=per)
    if not np.linalg.norm(x) > 1e-12:
        t.fail(key, "must not be zero (it is normalised)")
    return np.asarray(x, float)


def _obstacle(t: Table) -> Obstacle:
    kind = t.get("type", str, choices=("box", "plane"))
    pos = t.get("position", "vector", size=3, per="x, y, z [m]")
    if kind == "box":
        size = t.get("size", "vector", size=3, per="full extents x, y, z [m]")
        if not (size > 0).all():
            t.fail("size", "must be > 0 in every entry")
        ob = Obstacle("box", pos, size, quaternion=_unit(t, "quaternion", [0.0, 0.0, 0.0, 1.0]))
    else:
        ob = Obstacle("plane", pos, normal=_unit(t, "normal", [0.0, 0.0, 1.0]))
    t.done()
    return ob


def plant(eng: Engine, robot: Robot, s: Any) -> tuple[Plant, type[Simulator]]:
    """The plant of the engine, and the simulator class that runs it; ``s`` is [simulation]
    as read (plant_scale, plant_friction, saturate, external, holds; notes are added to)."""
    fr, sat, ext, holds = s.plant_friction, s.saturate, s.external, s.holds
    if eng.kind == "pinocchio":
        return Plant(robot, fr, saturate=sat, external=ext, holds=holds), Simulator
    try:
        p = MujocoPlant(robot, fr, sat, ext, holds, eng.options, s.plant_scale)
    except ConfigError as e:
        if eng.table is None:
            raise
        eng.table.fail("engine", str(e))
    s.notes += p.notes
    return p, EngineSimulator


class EngineSimulator(Simulator):
    """:class:`Simulator` on a :class:`MujocoPlant`: the trajectory (also a diverged run's)
    gets the plant's per-tick ``contact_count`` and ``contact_force`` logs, and its meta the
    engine and the model check (``model_mismatch``)."""

    plant: MujocoPlant

    def run(self, *args: Any, **kwargs: Any) -> Trajectory:
        try:
            tr = super().run(*args, **kwargs)
        except DivergenceError as e:
            if e.trajectory is not None:
                self._attach(e.trajectory)
            raise
        return self._attach(tr)

    def _attach(self, tr: Trajectory) -> Trajectory:
        tr.logs.update(self.plant.tick_log(len(tr.tau)))
        tr.meta["engine"] = "mujoco"
        tr.meta["model_mismatch"] = self.plant.model_mismatch
        return tr
