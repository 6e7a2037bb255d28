"""A built-in controller as strict JSON: what the C++ library reads (``vddo/core/lib/``).

The document (``format`` = ``"vddo-controller"``, ``version`` 1)::

    {"format": "vddo-controller", "version": 1,
     "kind": "task" | "joint",            # TaskControllerSpec | JointControllerSpec
     "dt": ΔT [s], "vector_space": bool,  # the model's configurations add as vectors
     "model": {"urdf": path, "free_flyer": bool, "base_pose": [x, y, z, qx, qy, qz, qw] | null,
               "mimic": bool, "locked_joints": {name: value},
               "nq", "nv", "frames": [names],  # checked by the C++ side
               "inertias": [[m, cx, cy, cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] per joint],
               "armature": [nv],
               "check": {"q": q_default, "M": M(q_default) rows}},
     "controller": {the spec's fields by name: TermSpec, PhaseLawSpec ... of specs.hpp}}

Enums are their names, matrices lists of rows, absent optionals null. The inertias (after any
``inertia_scale``) and the armature replace what the URDF gives, so a model whose masses were
changed in vddo is rebuilt as it is; the C++ side refuses a model whose M at q_default differs
from ``check`` by more than 1e-9 relative (a URDF that changed since).
"""

from __future__ import annotations

import json
from os.path import join
from typing import Any

import numpy as np
import pinocchio as pin

from vddo.exceptions import ConfigError

SPEC_FORMAT, SPEC_VERSION = "vddo-controller", 1


def plain(obj: Any) -> Any:
    """A typed spec of ``_core`` (and what it holds) as JSON values: a spec class by its
    fields (its bound properties, ``model`` left out), an enum by its name, an array as
    (nested) lists. Non-finite numbers are refused."""
    if obj is None or isinstance(obj, bool | str):
        return obj
    if isinstance(obj, int | float | np.floating | np.integer):
        x = obj.item() if isinstance(obj, np.generic) else obj
        if isinstance(x, float) and not np.isfinite(x):
            raise ConfigError(f"a spec value is not finite ({x}): JSON has no such number")
        return x
    if isinstance(obj, np.ndarray):
        return [plain(x) for x in obj.tolist()] if obj.ndim else plain(float(obj))
    if isinstance(obj, list | tuple):
        return [plain(x) for x in obj]
    if hasattr(type(obj), "__members__"):  # a pybind11 enum
        return obj.name
    fields = [k for k, p in vars(type(obj)).items() if isinstance(p, property) and k != "model"]
    return {k: plain(getattr(obj, k)) for k in fields}


def urdf_source(robot) -> tuple[str, bool]:
    """(URDF path, free-flyer root) the robot's model was built from, for the C++ side."""
    src = robot.source
    if src is None:
        raise ConfigError(f"robot {robot.name!r} was not loaded from a file: no URDF to name")
    if src.kind == "urdf":
        return src.path, False
    from example_robot_data import robots_loader as rl

    L = rl.ROBOTS[src.path]
    # a loader that does more than read its URDF (rotor parameters) is fine where what it adds
    # is in the document (the armature) — the C++ side checks M(q_default) either way
    if not L.urdf_filename or L.sdf_filename:
        raise ConfigError(
            f"robot {robot.name!r}: example-robot-data's model is not built from a URDF; the "
            "C++ library builds models from a URDF only"
        )
    df = join(L.path, L.urdf_subpath, L.urdf_filename)
    root = L.model_path or rl.getModelPath(df)
    return join(root, df), bool(L.free_flyer)


def model_json(robot) -> dict:
    """The ``model`` object of the document (see the module's docstring)."""
    path, free_flyer = urdf_source(robot)
    m = robot.model
    src = robot.source
    data = m.createData()
    q = robot.q_default
    M = pin.crba(m, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    inertias = []
    for Y in m.inertias:
        c, Ic = Y.lever, Y.inertia
        inertias.append([Y.mass, *c, Ic[0, 0], Ic[0, 1], Ic[1, 1], Ic[0, 2], Ic[1, 2], Ic[2, 2]])
    return {
        "urdf": str(path),
        "free_flyer": free_flyer,
        "base_pose": None if src.base_pose is None else list(src.base_pose),
        "mimic": bool(src.mimic),
        "locked_joints": {k: float(v) for k, v in src.locked.items()},
        "nq": m.nq,
        "nv": m.nv,
        "frames": [f.name for f in m.frames],
        "inertias": plain(np.array(inertias)),
        "armature": plain(np.asarray(m.armature, float)),
        "check": {"q": plain(np.asarray(q, float)), "M": plain(M)},
    }


def spec_json(controller, spec, dt: float) -> str:
    """The JSON text of ``controller`` (whose typed spec is ``spec``) at the period ``dt``."""
    from vddo.core import core as _core
    from vddo.dynamics.rk4 import integrator

    kind = "task" if isinstance(spec, _core.TaskControllerSpec) else "joint"
    doc = {
        "format": SPEC_FORMAT,
        "version": SPEC_VERSION,
        "kind": kind,
        "dt": float(dt),
        "vector_space": integrator(controller.robot.model) is np.add,
        "model": model_json(controller.robot),
        "controller": plain(spec),
    }
    return json.dumps(doc, allow_nan=False, indent=1)
