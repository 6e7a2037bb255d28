"""Where scenarios are: the embedded default, the shipped examples, a path or an example name."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from vddo.exceptions import ScenarioError


def default_scenario_path() -> Path:
    return Path(str(resources.files("vddo.scenario") / "default_scenario.toml"))


def examples_dir() -> Path:
    root = Path(__file__).resolve().parents[2]
    if (root / "pyproject.toml").is_file() and (root / "examples").is_dir():  # a checkout
        return root / "examples"
    return Path(str(resources.files("vddo.examples")))


def example_names() -> list[str]:
    return sorted(p.stem for p in examples_dir().glob("*.toml"))


def resolve_path(spec: str | None) -> Path:
    """A scenario path, an example name, or None (the embedded default)."""
    if spec is None:
        return default_scenario_path()
    p = Path(spec)
    if p.is_file():
        return p
    q = examples_dir() / f"{spec}.toml"
    if q.is_file():
        return q
    raise ScenarioError(
        f"scenario {spec!r} is not a file nor an example; examples: {', '.join(example_names())}"
    )
