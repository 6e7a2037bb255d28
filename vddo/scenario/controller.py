"""``vddo.load_controller``: a scenario's controller for a loop of yours."""

from __future__ import annotations

from pathlib import Path

from vddo.control.deployed import DeployedController
from vddo.scenario.loader import load, loads
from vddo.scenario.scenario import Scenario


def load_controller(
    scenario: Scenario | str | Path | None = None, compiled: bool | None = None
) -> DeployedController:
    """The controller of ``scenario`` as a :class:`~vddo.control.deployed.DeployedController`:
    ``compute(q, v, t=None) -> τ`` once per control tick, ``reset()``, the task quantities of
    the last call as read-only views, ``spec()`` the JSON of the C++ library.

    Args:
        scenario: a :class:`Scenario`, a path or example name (as :func:`vddo.load_scenario`
            takes), TOML text (a string with a line break), or None for the default scenario.
        compiled: None runs in the compiled core where the controller is built in, False the
            Python controller, True requires the core.

    It is a new controller of its own when the scenario is read here; a Scenario given keeps
    its controller shared with its simulator (``scenario.simulator.controller``): a run resets
    it.
    """
    if not isinstance(scenario, Scenario):
        if isinstance(scenario, str) and "\n" in scenario:
            scenario = loads(scenario)
        else:
            scenario = load(scenario)
    return DeployedController(scenario.controller, scenario.simulator.dt, compiled)
