import json
import os
from pathlib import Path

import numpy as np
import pytest

from vddo import core as _core
from vddo import scenario
from vddo.model import Robot

COMPILED = pytest.param("compiled", marks=pytest.mark.core)
"""The "compiled" value of a backend parameter: skipped where the core is off."""


def pytest_sessionstart(session):
    # CI builds the core and must not pass by skipping its tests
    if os.environ.get("VDDO_REQUIRE_CORE") == "1" and _core.core is None:
        raise pytest.UsageError(f"VDDO_REQUIRE_CORE=1 but {_core.unavailable}")


def pytest_collection_modifyitems(config, items):
    if _core.core is not None:
        return
    skip = pytest.mark.skip(reason=_core.unavailable)
    for item in items:
        if "core" in item.keywords:
            item.add_marker(skip)


ROBOTS = ["planar_3dof", "ur5", "panda", "double_pendulum_continuous"]


@pytest.fixture(scope="session")
def robots():
    return {n: Robot.load(n) for n in [*ROBOTS, "vertical_1dof", "double_pendulum"]}


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


PLANAR_ENERGY = """name = "planar_energy"
[robot]
name = "planar_3dof"
[[constraint]]
type = "joint"
joint = "joint2"
[[constraint]]
type = "joint"
joint = "joint3"
[nullspace]
type = "energy"
potential = "joint"
k_n = 5.0
d_n = 8.0
H_d = 1.0
[simulation]
dt = 0.002
t_final = 30.0
"""
"""The planar arm's joint-space energy case (Garofalo's G32 set-up), sampled, no start given."""


GOOD = (scenario.examples_dir() / "planar3_joint_spiric.toml").read_text()
"""The planar3_joint_spiric example's text: the scenario the CLI and output tests run or vary."""


def _refuse(name):
    raise ValueError(f"non-standard JSON constant {name}")


def strict_json(text: str):
    """``text`` parsed as strict JSON: NaN and ±Infinity are refused, not read."""
    return json.loads(text, parse_constant=_refuse)


def strict_load(path) -> dict:
    """The strict JSON file at ``path``."""
    return strict_json(Path(path).read_text())


def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` with its bytes and mode (to prove nothing changed)."""
    return {
        str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mode)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def one_error_line(capsys) -> str:
    """What a refused command wrote to stderr: one ``vddo: error:`` line, no traceback."""
    err = capsys.readouterr().err
    assert err.startswith("vddo: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    return err.rstrip("\n")


def variant(folder: Path, old: str, new: str, text: str = GOOD, count: int = -1) -> Path:
    """``folder``/v.toml: ``text`` with ``old`` (which must be in it) replaced by ``new``."""
    assert old in text, old
    f = folder / "v.toml"
    f.write_text(text.replace(old, new, count))
    return f


@pytest.fixture
def user_folder(tmp_path, monkeypatch):
    """A working folder holding a user's scenario, notes and a folder of their own."""
    (tmp_path / "my.toml").write_text(GOOD)
    (tmp_path / "notes.txt").write_text("my notes\n")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "data.csv").write_text("1,2,3\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path
