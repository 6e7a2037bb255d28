"""Scenarios: TOML files → a validated :class:`Scenario` (robot, controller, simulator)."""

from vddo.scenario.loader import load, loads
from vddo.scenario.paths import default_scenario_path, example_names, examples_dir, resolve_path
from vddo.scenario.scenario import Scenario

__all__ = [
    "Scenario",
    "default_scenario_path",
    "example_names",
    "examples_dir",
    "load",
    "loads",
    "resolve_path",
]
