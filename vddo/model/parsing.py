"""Building Pinocchio models from files without surprises: a URDF's bytes are checked before the
parser sees them, what the C++ parser prints on fd 2 is caught and folded into one error line,
and reductions (welding a base, locking joints) survive duplicate frame names and inconsistent
limits that Pinocchio's ``buildReducedModel`` rejects."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections import defaultdict

import numpy as np
import pinocchio as pin

from vddo.exceptions import RobotError


class _Said:
    text = ""


@contextlib.contextmanager
def captured_fd2():
    """Redirect file descriptor 2 to a temporary file for the block; the yielded object's
    ``text`` is what was written there (C++ libraries such as urdfdom write to fd 2 directly,
    past ``sys.stderr``). The redirection is process-wide while the block runs."""
    said = _Said()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield said
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            said.text = tmp.read().decode("utf-8", "replace")


def parser_said(text: str, limit: int = 3) -> str:
    """The parser's own lines in one: "Error: X at line N in file.cpp" pairs become "X"."""
    out = []
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith("at line "):  # the C++ source location
            continue
        for tag in ("Error:", "Warning:"):
            if line.startswith(tag):
                line = line[len(tag) :].strip()
        if line and line not in out:
            out.append(line)
    return "; ".join(out[:limit])


def check_utf8(path: str, data: bytes) -> None:
    """Refuse a file that is not UTF-8 text (Pinocchio would build names Python cannot read)."""
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise RobotError(
            f"URDF file {path!r} is not UTF-8 text: byte 0x{data[e.start]:02x} at line {line}, "
            f"column {col}; save it as UTF-8 (names and attributes must be UTF-8)",
            name=path,
        ) from None


def build_urdf(path: str, *args, what: str | None = None, said: list | None = None, **kwargs):
    """``pin.buildModelFromUrdf(path, *args, **kwargs)`` with the file checked for UTF-8 first
    and the parser's fd-2 output caught: folded into the RobotError where the parse fails;
    where it succeeds anyway (urdfdom drops an element it cannot read, e.g. an <inertial>
    without <mass>, and says so) appended, in one line, to ``said`` if given. ``what`` names
    the file in the message (default ``URDF file 'path'``)."""
    what = what or f"URDF file {path!r}"
    with open(path, "rb") as f:
        check_utf8(path, f.read())
    with captured_fd2() as out:
        try:
            model = pin.buildModelFromUrdf(path, *args, **kwargs)
            err = None
        except Exception as e:  # Pinocchio raises ValueError/RuntimeError with its parser's text
            err = e
    if err is None:
        if said is not None and parser_said(out.text):
            said.append(parser_said(out.text))
        return model
    first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    extra = parser_said(out.text)
    raise RobotError(
        f"{what} is malformed: {first}" + (f" (the URDF parser said: {extra})" if extra else ""),
        name=path,
    ) from None


def erd_loader_model(name: str, sdf: bool = False):
    """(model, q0) of example-robot-data's own loader for ``name`` (one that does more than
    build a URDF), its failures as one RobotError: an SDF model where this Pinocchio has no
    SDFormat, or whatever the loader raised, with what the URDF parser printed."""
    if sdf and not hasattr(pin, "buildModelFromSdf"):
        raise RobotError(
            f"example-robot-data's {name!r} is an SDF model and this Pinocchio "
            f"{pin.__version__} was built without SDFormat support (no pin.buildModelFromSdf): "
            "choose a URDF robot (`vddo list`) or give a URDF of it",
            name=name,
        )
    import example_robot_data as erd

    try:
        with captured_fd2() as said:
            w = erd.load(name)
    except Exception as e:  # the loaders raise whatever their own code or Pinocchio raise
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        extra = parser_said(said.text)
        raise RobotError(
            f"example-robot-data's {name!r} could not be loaded: {type(e).__name__}: {first}"
            + (f" (the URDF parser said: {extra})" if extra else "")
            + "; choose another robot (`vddo list`) or give its URDF",
            name=name,
        ) from None
    return w.model, np.asarray(w.q0, float)


# ------------------------------------------------------------------ reductions
# (lower, upper, sign): the lower bound Pinocchio's URDF parser stores for a URDF's single
# value u is sign·u (it keeps the velocity bound as a magnitude on both sides)
_LIMIT_PAIRS = (
    ("lowerVelocityLimit", "upperVelocityLimit", 1.0),
    ("lowerEffortLimit", "upperEffortLimit", -1.0),
    ("lowerDryFrictionLimit", "upperDryFrictionLimit", -1.0),
)


def _consistent_limits(model: pin.Model) -> None:
    """Where a lower velocity/effort/friction bound exceeds its upper one (a model assembled by
    hand: example-robot-data's talos_legs leaves its lower velocity bounds at +max), the lower
    bound becomes what the URDF parser would store for the upper one. ``buildReducedModel``
    refuses such a model otherwise."""
    for lo_name, hi_name, sign in _LIMIT_PAIRS:
        if not hasattr(model, lo_name):  # Pinocchio < 4 keeps one symmetric limit
            continue
        lo, hi = np.array(getattr(model, lo_name)), np.array(getattr(model, hi_name))
        bad = lo > hi
        if bad.any():
            lo[bad] = sign * hi[bad]
            setattr(model, lo_name, lo)


def reduce_model(full: pin.Model, joint_ids, q_ref: np.ndarray, geometry=None):
    """``pin.buildReducedModel(full, [geometry,] joint_ids, q_ref)`` for any model: frames that
    share a name (a joint frame and a body frame named alike, as in ANYmal C, which the
    reduction's name lookups reject) carry unique names during the reduction and get their own
    back afterwards; inconsistent limits are made consistent first. ``full`` is not changed.
    Returns the reduced model (and geometry when one is given)."""
    model = full.copy()
    _consistent_limits(model)
    by_name = defaultdict(list)
    for i, f in enumerate(model.frames):
        by_name[f.name].append(i)
    real = {}
    for name, ids in by_name.items():
        if len(ids) < 2:
            continue
        # the reduction looks a locked joint's frame up by the joint's name: that one keeps it
        keep = next(
            (
                i
                for i in ids
                if model.frames[i].type == pin.FrameType.JOINT
                and model.names[model.frames[i].parentJoint] == name
            ),
            ids[0],
        )
        for i in ids:
            if i != keep:
                tmp = f"{name}\x1fvddo{i}"
                model.frames[i].name = tmp
                real[tmp] = name
    if geometry is None:
        reduced = pin.buildReducedModel(model, list(joint_ids), q_ref)
        geom = None
    else:
        reduced, geom = pin.buildReducedModel(model, geometry, list(joint_ids), q_ref)
    for f in reduced.frames:
        if f.name in real:
            f.name = real[f.name]
    return reduced if geometry is None else (reduced, geom)


MASS_MAX = 1e6
"""Largest body mass [kg] (or rotational inertia [kg·m²], or CoM offset ×1e3 [m]) accepted."""


def check_inertias(model: pin.Model, name: str) -> None:
    """Refuse a model whose bodies carry a non-finite, negative or absurd inertia (a URDF typo
    such as ``ixy="1e308"`` would otherwise fail deep inside the dynamics)."""
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        m, c, I = float(Y.mass), np.asarray(Y.lever), np.asarray(Y.inertia)
        what = None
        if not (np.isfinite(m) and np.isfinite(c).all() and np.isfinite(I).all()):
            what = "is not finite"
        elif not 0.0 <= m <= MASS_MAX or np.abs(I).max() > MASS_MAX or np.abs(c).max() > 1e3:
            what = f"is out of range (mass {m:.3g} kg, max |I| {np.abs(I).max():.3g} kg·m²)"
        elif np.linalg.eigvalsh(0.5 * (I + I.T)).min() < -1e-9 * max(1.0, np.abs(I).max()):
            what = "has a rotational inertia that is not positive semidefinite"
        if what:
            raise RobotError(
                f"robot {name!r}: the inertia of the body moved by joint {model.names[j]!r} "
                f"{what}; fix its <inertial> in the URDF",
                name=name,
            )
