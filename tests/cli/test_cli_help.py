"""Issue 25 (the command line): ``vddo --version`` from one source, help text on every option,
``vddo list --robots`` naming every robot vddo loads with nq and nv."""

import argparse
import re

import pytest

import vddo
from vddo.cli.commands import build_parser, main


def test_version_is_the_packages(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"vddo {vddo.__version__}"


def _subparsers(p: argparse.ArgumentParser):
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            yield from a.choices.items()


def test_every_option_of_every_command_has_help():
    missing = []
    for name, sp in [("vddo", build_parser()), *_subparsers(build_parser())]:
        for a in sp._actions:
            if isinstance(a, argparse._HelpAction | argparse._SubParsersAction):
                continue
            if not a.help:
                missing.append(f"{name} {'/'.join(a.option_strings) or a.dest}")
    assert missing == [], missing


def test_list_names_every_robot_with_its_sizes(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "example-robot-data, any of its names works" in out and "--robots" in out
    assert main(["list", "--robots"]) == 0
    rows = capsys.readouterr().out.splitlines()
    from vddo.model import robot_names
    from vddo.model.resources import erd_names

    own = robot_names()  # a name in both (panda, ur5 …) once, as robots/ has it
    names = [r.split()[0] for r in rows]
    assert names == [*own, *(n for n in erd_names() if n not in own)]
    assert len(names) == len(set(names)) and set(own) & set(erd_names())
    sized = [r for r in rows if re.search(r"nq = +\d+, nv = +\d+", r)]
    assert len(sized) >= len(rows) - 5  # the few that cannot load say why
    assert any("ur5 " in r and "nq =   6, nv =   6" in r for r in rows)
    assert any(r.startswith("talos ") and "fixed_base = true" in r for r in rows)


def test_the_version_is_written_once():
    """pyproject.toml reads it from vddo/__init__.py (setuptools' attr, without importing)."""
    import tomllib
    from pathlib import Path

    root = Path(__file__).parents[2]
    meta = tomllib.loads((root / "pyproject.toml").read_text())
    assert "version" not in meta["project"] and "version" in meta["project"]["dynamic"]
    assert meta["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "vddo.__version__"}
    assert (root / "LICENSE").read_text().startswith("BSD 3-Clause License")
    assert meta["project"]["license"] == {"text": "BSD-3-Clause"}
