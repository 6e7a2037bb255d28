"""``vddo list`` (robots, scenarios, reproductions) and the version ``vddo --version`` prints."""

from __future__ import annotations

import argparse


def cmd_list(a) -> int:
    from vddo import scenario
    from vddo.model import robot_names
    from vddo.model.resources import erd_names

    if a.robots:
        from vddo.model import Robot
        from vddo.model.parsing import captured_fd2

        own = robot_names()
        # a name in both is robots/' (Robot.load looks there first): listed once
        for name in [*own, *(n for n in erd_names() if n not in own)]:
            print(f"{name:28s} {_describe(Robot, captured_fd2, name)}")
        return 0
    print("robots (robots/):", ", ".join(robot_names()))
    print(
        "robots (example-robot-data, any of its names works): "
        f"{len(erd_names())} names; `vddo list --robots` lists them with nq and nv"
    )
    print("scenarios (examples/):", ", ".join(scenario.example_names()))
    print("reproductions: zda-letter, zda-interaction, garofalo")
    return 0


def version_text() -> str:
    """The installed package's version (one source: vddo.__version__ at build time)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("vddo")
    except PackageNotFoundError:  # a source tree that was never installed
        return "(not installed)"


def _describe(Robot, captured_fd2, name: str) -> str:
    """'nq = …, nv = …' of a robot as vddo loads it (welded where its base floats), or why it
    cannot be loaded."""
    from vddo.exceptions import VddoError

    try:
        with captured_fd2():
            r = Robot.load(name)
        return f"nq = {r.nq:3d}, nv = {r.nv:3d}"
    except VddoError as e:
        if "floating base" not in str(e):
            return "cannot be loaded: " + " ".join(str(e).split())[:90]
    try:
        with captured_fd2():
            r = Robot.load(name, fixed_base=True)
        return f"nq = {r.nq:3d}, nv = {r.nv:3d} with fixed_base = true (its base floats)"
    except VddoError as e:
        return "cannot be loaded: " + " ".join(str(e).split())[:90]


class VersionAction(argparse.Action):
    """``--version``: argparse's version action, with the version looked up only when asked
    (importlib.metadata costs 30–40 ms of every command's start otherwise)."""

    def __init__(
        self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None
    ):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"vddo {version_text()}")
        parser.exit()
