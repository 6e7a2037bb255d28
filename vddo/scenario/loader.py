"""TOML scenario files → robot, controller, simulator; validated before anything runs.

A scenario (see ``examples/`` and README "Scenario format")::

    name = "planar3_joint_spiric"
    [robot]        name = "planar_3dof"  (or urdf = "path.urdf"), locked_joints = {...}
    [[constraint]] type = "joint" | "position" | "angle", with joint / frame, axis, target, ...
    [constraint_controller] K_x, D_x
    [nullspace]    type = "energy" (potential, k_n, d_n, H_d, ...) | "phase" (coordinate)
    [orbit]        type = "circle" | "ellipse" | "superellipse" | "spiric" | "formula", ...
    [law]          type = "zda" | "vddo" | "vddo_ir", K_omega, gain, w_F, u0, w_u
    [[joint_orbit]] joint, [joint_orbit.orbit], [joint_orbit.law]   (per-joint computed torque)
    [controller]   inertia_scale, friction_compensation = {viscous, coulomb}
    [simulation]   dt, substeps, t_final, q0, v0, sampled, predict, saturate, noise_std, seed,
                   incomputable, [simulation.plant], [[simulation.hold]], [[simulation.external]]

Every error is a :class:`ScenarioError` naming the file, the key path and what is allowed.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from vddo.exceptions import ScenarioError, VddoError
from vddo.scenario.build import build
from vddo.scenario.paths import resolve_path
from vddo.scenario.scenario import Scenario
from vddo.scenario.table import MAX_DEPTH


def load(spec: str | Path | None = None, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file (path, example name or None for the default)."""
    path = resolve_path(None if spec is None else str(spec))
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a text file (a TOML scenario is UTF-8 text)") from None
    return loads(text, str(path), overrides)


def loads(text: str, file: str = "<scenario>", overrides: dict[str, Any] | None = None) -> Scenario:
    """Validate a scenario given as TOML text; ``file`` names it in errors and anchors its
    relative paths (a ``urdf`` path is relative to the file's folder)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{file}: not valid TOML: {e}") from None
    except ValueError:  # Python refuses to read an integer of more than 4300 digits
        key = _where(text, lambda line: re.search(r"\d{4300}", line) is not None)
        raise ScenarioError(
            f"{file}: {key}an integer of more than 4300 digits (TOML integers are 64-bit)",
            file=file,
        ) from None
    except RecursionError:  # tomllib parses nested arrays recursively: ~500 levels
        key = _where(text, _deeper_than(MAX_DEPTH))
        raise ScenarioError(
            f"{file}: {key}arrays or inline tables nested too deeply for the TOML reader "
            f"(a scenario needs at most {MAX_DEPTH} levels)",
            file=file,
        ) from None
    if overrides:
        raw = _merge(raw, overrides)
    try:
        sc = build(raw, file)
    except ScenarioError:
        raise
    except VddoError as e:  # a robot/config error raised while building: name the file
        raise ScenarioError(f"{file}: {' '.join(str(e).split())}") from None
    except RecursionError:
        raise ScenarioError(f"{file}: nested too deeply") from None
    sc.text, sc.overrides = text, dict(overrides or {})
    return sc


def _where(text: str, bad: Callable[[str], bool]) -> str:
    """``"[table.key] (line n) "`` of the first line where ``bad(line)``, or ``""``: where
    the TOML reader failed without saying (a RecursionError, a ValueError). A heuristic (a
    multi-line array is named by the line it goes deep on), good enough for a message."""
    table = ""
    for n, line in enumerate(text.splitlines(), 1):
        head = re.match(r"\s*\[\[?\s*([^\]\[=]+?)\s*\]\]?\s*(#.*)?$", line)
        if head:
            table = head.group(1)
        elif bad(line):
            key = line.split("=")[0].strip() if "=" in line else ""
            path = ".".join(p for p in (table, key) if p)
            return f"[{path}] (line {n}) " if path else f"(line {n}) "
    return ""


def _deeper_than(limit: int) -> Callable[[str], bool]:
    depth = 0

    def bad(line: str) -> bool:  # brackets open across lines: the depth carries over
        nonlocal depth
        for ch in line:
            depth += (ch in "[{") - (ch in "]}")
            if depth > limit:
                return True
        return False

    return bad


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(a[k], v) if isinstance(v, dict) and isinstance(a.get(k), dict) else v
    return out
