"""Readers of the tables that describe one object each: a constraint term, an orbit, a phase law,
a friction model. Defaults come from the constructors (:func:`~vddo.scenario.table.default_of`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from vddo.dynamics.friction import Compensation, Friction
from vddo.exceptions import RobotError, ScenarioError, VddoError
from vddo.model import Robot
from vddo.phase.fourier import MAX_ORDER, FourierOrbit, data_normalisation, fit_fourier
from vddo.phase.laws import (
    LAWS,
    VDDO,
    VDDOIR,
    ZDAVDDO,
    Gain,
    PhaseLaw,
    default_K_omega,
    orbit_acceleration,
)
from vddo.phase.orbits import (
    ORBITS,
    Ellipse,
    FormulaOrbit,
    Normalisation,
    Orbit,
    SpiricSection,
    SuperEllipse,
    closed_orbit_problem,
)
from vddo.phase.samples import read_samples
from vddo.scenario.rotations import ROTATIONS, rotation_term
from vddo.scenario.table import Table, brief, default_of, nonnegative, positive
from vddo.task.terms import ConstraintTerm, FramePlanarAngle, FramePosition, JointOffset

AXES = ("x", "y", "z")
SIGNED_AXES = ("x", "y", "z", "-x", "-y", "-z")
ORBIT_KINDS = (*ORBITS, "fourier", "data")


def robot(rt: Table, file: str) -> tuple[Robot, str]:
    """[robot]: the robot loaded, and its spec (a name, or the URDF's absolute path)."""
    if rt.has("urdf") == rt.has("name"):
        rt.fail("", "give exactly one of name (robots/ or example-robot-data) or urdf (a path)")
    key = "urdf" if rt.has("urdf") else "name"
    spec = rt.get(key, str)
    if key == "urdf" and not Path(spec).is_absolute():
        spec = str((Path(file).parent / spec).resolve())
    locked = rt.numbers("locked_joints", default={}, desc="a table of joint = value")
    fixed = rt.get("fixed_base", bool, default=default_of(Robot.load, "fixed_base"))
    pose = rt.get(
        "base_pose",
        "vector",
        default=default_of(Robot.load, "base_pose"),
        size=7,
        per="x, y, z, qx, qy, qz, qw",
    )
    if pose is not None and not fixed:
        rt.fail("base_pose", "applies with fixed_base = true")
    ee = rt.get("ee_frame", str, default=default_of(Robot.load, "ee_frame"))
    q_default = rt.get("q_default", "vector", default=default_of(Robot.load, "q_default"))
    mimic = rt.get("mimic", bool, default=default_of(Robot.load, "mimic"))
    dirs = rt.get("package_dirs", list, default=[], desc="an array of folder paths")
    if not all(isinstance(d, str) and "\x00" not in d for d in dirs):
        rt.fail("package_dirs", "must be an array of folder paths (no NUL character)")
    dirs = [d if Path(d).is_absolute() else str((Path(file).parent / d).resolve()) for d in dirs]
    rt.done()
    try:
        r = Robot.load(
            spec,
            locked_joints=locked,
            fixed_base=fixed,
            base_pose=pose,
            ee_frame=ee,
            package_dirs=dirs,
            mimic=mimic,
            q_default=q_default,  # either size: before or after the joints vddo locks
        )
    except RobotError as e:
        msg = " ".join(str(e).split())
        if q_default is not None and "q_default" in msg:
            rt.fail("q_default", msg)
        rt.fail("ee_frame" if ee is not None and getattr(e, "name", None) == ee else "", msg)
    except OSError as e:  # a name or path the system cannot take (longer than NAME_MAX)
        rt.fail(key, f"cannot be read as a path: {e.strerror}")
    return r, spec


def friction(t: Table, n: int, allow=()) -> Friction:
    """A friction table of a robot with ``n`` = nv joints (a vector has one entry per joint)."""
    for k in allow:
        t.used.add(k)
    per = f"a number, or one per joint: nv = {n}"

    def coefficient(key):
        d = default_of(Friction, key)
        return t.get(key, "num_or_vector", default=d, check=nonnegative, size=n, per=per)

    fr = Friction(
        coefficient("viscous"),
        coefficient("coulomb"),
        t.get("eps", float, default=default_of(Friction, "eps"), check=positive),
    )
    t.done()
    return fr


def q_layout(robot: Robot) -> str:
    """nq (and nv, where they differ) with every joint's q slots, for error messages."""
    m = robot.model
    slots = []
    for j in range(1, m.njoints):
        i, k = m.idx_qs[j], m.nqs[j]
        what = " (cos, sin)" if k == 2 and m.nvs[j] == 1 else ""
        slots.append(f"{m.names[j]} q[{i}]" if k == 1 else f"{m.names[j]} q[{i}:{i + k}]{what}")
    alt = f", or nv = {robot.nv} angles (one per joint)" if robot.nq != robot.nv else ""
    return f"nq = {robot.nq}{alt}: {', '.join(slots)}"


def fc_term(fc: Friction, n: int) -> Compensation:
    return Compensation(fc, n)


def terms(t: Table, robot: Robot, notes: list | None = None) -> list[ConstraintTerm]:
    """A [[constraint]] table: one term, or for ``type = "joints"`` one joint offset per joint
    (``joints`` a list of names or ``"*"`` for every joint but those in ``except``; ``targets``
    one per joint, default their values in q_default)."""
    if t.data.get("type") != "joints":
        return [term(t, robot, notes=notes)]
    t.get("type", str)
    spec = t.get("joints", (list, str), desc='a list of joint names or "*"')
    skip = t.get("except", list, default=[], desc="an array of joint names")
    for j in skip:
        if not isinstance(j, str):
            t.fail("except", f"must be an array of joint names, got {brief(j)} in it")
        if j not in robot.joint_names:
            t.fail("except", f"unknown joint {j!r}; joints: {', '.join(robot.joint_names)}")
    if spec == "*":
        names = [
            j
            for j in robot.joint_names
            if j not in skip and robot.model.nvs[robot.joint_id(j)] == 1
        ]
    elif isinstance(spec, list) and all(isinstance(j, str) for j in spec):
        names = spec
    else:
        t.fail("joints", 'must be a list of joint names or "*"')
    for j in names:
        if j not in robot.joint_names:
            t.fail("joints", f"unknown joint {j!r}; joints: {', '.join(robot.joint_names)}")
    targets = t.get("targets", "vector", default=None, size=len(names), per="one per joint")
    if targets is None:
        targets = [joint_value(robot, j) for j in names]
    t.done()
    if not names:
        t.fail("joints", "selects no joint")
    return [JointOffset(robot, j, float(x)) for j, x in zip(names, targets, strict=True)]


def joint_value(robot: Robot, joint: str) -> float:
    """A 1-DOF joint's value in q_default (the angle of a continuous joint's (cos, sin))."""
    i = robot.joint_q_index(joint)
    q = robot.q_default
    if robot.model.nqs[robot.joint_id(joint)] == 2:
        return float(np.arctan2(q[i + 1], q[i]))
    return float(q[i])


def limits(robot: Robot, joint: str) -> tuple[float, float] | None:
    """A 1-DOF joint's finite position limits (None for continuous or unlimited joints)."""
    if robot.model.nqs[robot.joint_id(joint)] != 1:
        return None
    return q_limits(robot, robot.joint_q_index(joint))


def q_limits(robot: Robot, i: int) -> tuple[float, float] | None:
    """The finite position limits of configuration entry ``i`` (None where unlimited)."""
    lo, hi = float(robot.model.lowerPositionLimit[i]), float(robot.model.upperPositionLimit[i])
    return (lo, hi) if np.isfinite(lo) and np.isfinite(hi) and hi > lo else None


def default_frame(robot: Robot, notes: list | None = None) -> str:
    """The robot's end-effector frame, or (none declared) the tip of its longest chain."""
    if robot.ee_frame:
        return robot.ee_frame
    tips = robot.tip_frames()
    if not tips:
        return ""
    if notes is not None:
        notes.append(
            f"no ee_frame declared: frame-less terms use {tips[0]!r}, the longest chain's tip"
        )
    robot.ee_frame = tips[0]
    return tips[0]


def term(
    t: Table, robot: Robot, target_key: bool = True, notes: list | None = None
) -> ConstraintTerm:
    kind = t.get("type", str, choices=("joint", "joints", "position", "angle", *ROTATIONS))
    if kind in ROTATIONS:
        return rotation_term(t, robot, kind, default_frame(robot, notes), target_key)
    target = t.get("target", float, default=0.0) if target_key else 0.0
    if kind == "joint":
        term = JointOffset(robot, t.get("joint", str, choices=robot.joint_names), target)
    else:
        frame = t.get("frame", str, default=default_frame(robot, notes))
        try:
            robot.frame_id(frame)
        except RobotError as e:
            t.fail("frame", " ".join(str(e).split()))
        if kind == "position":
            term = FramePosition(robot, frame, t.get("axis", str, choices=AXES), target)
        else:
            d = FramePlanarAngle
            term = FramePlanarAngle(
                robot,
                frame,
                target,
                axis=t.get("axis", str, default=default_of(d, "axis"), choices=AXES),
                zero=t.get("zero", str, default=default_of(d, "zero"), choices=SIGNED_AXES),
                frame_axis=t.get(
                    "frame_axis", str, default=default_of(d, "frame_axis"), choices=SIGNED_AXES
                ),
            )
    t.done()
    return term


def orbit(t: Table, home: float | None = None, notes: list | None = None, limits=None) -> Orbit:
    """[orbit]: the curve and its normalisation. ``theta_c`` defaults to ``home``, the phase
    coordinate's value at the home posture (the projected q_default), where given — an orbit
    about 0 would leave the limits of a joint whose range does not hold 0 — moved by the least
    amount that keeps the orbit's range inside the coordinate's ``limits`` (lower, upper) with a
    2 % margin; where the default size (``alpha_theta`` not given) does not fit at all, the
    orbit is scaled to span 80 % of that room. A given size that does not fit is the user's (the
    pre-run analysis warns). A ``data`` orbit takes its centre and size from its samples."""
    if t.data.get("type") == "data":
        return _data_orbit(t, notes)
    o = _orbit(t, default_of(Normalisation, "theta_c"))
    if home is None or t.has("theta_c"):
        return o
    poly = np.vstack(o.curve_bar(400))[:, 0] / o.norm.alpha_theta  # θ − θ_c along the curve
    centre, why = float(home), "the phase coordinate at the home posture"
    if limits is not None:
        margin = 0.02 * (limits[1] - limits[0])
        room = limits[1] - limits[0] - 2 * margin
        span = float(poly.max() - poly.min())
        if span > room and not t.has("alpha_theta"):  # the default size does not fit: 80 %
            k = span / (0.8 * room)
            # α_ω with it (where not given): the same period Ω = α_θ/α_ω, a smaller motion
            a_w = o.norm.alpha_omega * (1.0 if t.has("alpha_omega") else k)
            o.norm = dataclasses.replace(
                o.norm, alpha_theta=o.norm.alpha_theta * k, alpha_omega=a_w
            )
            poly = poly / k
            if notes is not None:
                notes.append(
                    f"orbit alpha_theta = {o.norm.alpha_theta:.4g}, alpha_omega = {a_w:.4g}: the "
                    f"orbit spans 80 % of the joint's range [{limits[0]:.4g}, {limits[1]:.4g}] "
                    "(the default size did not fit); [orbit] alpha_theta sets it"
                )
        lo, hi = limits[0] - poly.min() + margin, limits[1] - poly.max() - margin
        if lo <= hi and not lo <= centre <= hi:
            centre = float(np.clip(centre, lo, hi))
            why += f" ({home:.4g}), moved to keep the orbit inside the joint's limits"
    o.norm = dataclasses.replace(o.norm, theta_c=centre)
    if abs(centre) > 1e-12 and notes is not None:
        notes.append(f"orbit centre theta_c = {centre:.4g}: {why}; [orbit] theta_c sets it")
    return o


def _orbit(t: Table, centre: float) -> Orbit:
    kind = t.get("type", str, choices=ORBIT_KINDS)
    N = Normalisation
    norm = N(
        t.get("alpha_theta", float, default=default_of(N, "alpha_theta"), check=positive),
        t.get("alpha_omega", float, default=default_of(N, "alpha_omega"), check=positive),
        t.get("theta_c", float, default=centre),
        t.get("omega_c", float, default=default_of(N, "omega_c")),
    )
    if kind in ("circle", "ellipse"):
        o = Ellipse(
            t.get("a", float, default=default_of(Ellipse, "a"), check=positive),
            t.get("b", float, default=default_of(Ellipse, "b"), check=positive),
            norm=norm,
        )
    elif kind == "superellipse":
        n = t.get(
            "n",
            float,
            default=default_of(SuperEllipse, "n"),
            check=lambda x: None if x > 1 else "must be > 1",
        )
        o = SuperEllipse(n, norm=norm)
    elif kind == "spiric":
        S = SpiricSection
        o = S(
            t.get("C1", float, default=default_of(S, "C1")),
            t.get("C2", float, default=default_of(S, "C2")),
            t.get("C3", float, default=default_of(S, "C3")),
            norm=norm,
        )
    elif kind == "fourier":
        try:
            o = FourierOrbit(
                t.get("cosine", "vector"), t.get("sine", "vector", default=None), norm=norm
            )
        except VddoError as e:
            t.fail("cosine", str(e))
    else:
        try:
            o = FormulaOrbit(
                t.get("formula", str),
                norm=norm,
                extent=t.get(
                    "extent", float, default=default_of(FormulaOrbit, "extent"), check=positive
                ),
            )
        except ScenarioError:
            raise
        except VddoError as e:
            t.fail("formula", str(e))
    t.done()
    problem = closed_orbit_problem(o)
    if problem:
        t.fail("", f"{problem} (a {kind} orbit must be a bounded closed curve around its centre)")
    return o


def _data_orbit(t: Table, notes: list | None) -> Orbit:
    """[orbit] type = "data": a :class:`FourierOrbit` fitted to the samples in ``file``
    (:func:`~vddo.phase.samples.read_samples`; relative to the scenario file), of ``order`` or
    the cross-validated one, normalised by the data (:func:`data_normalisation`) where the
    keys are not given; the fit is reported as a note."""
    t.get("type", str, choices=ORBIT_KINDS)
    spec = t.get("file", str, desc="a CSV or .npz path (relative to the scenario file)")
    path = Path(spec) if Path(spec).is_absolute() else Path(t.file).parent / spec
    order = t.get(
        "order", (int, str), default="auto", desc=f'"auto" or an integer in [0, {MAX_ORDER}]'
    )
    if order != "auto" and (isinstance(order, bool | str) or not 0 <= order <= MAX_ORDER):
        t.fail("order", f'must be "auto" or an integer in [0, {MAX_ORDER}], got {brief(order)}')
    try:
        theta, omega, what = read_samples(path)
        d = data_normalisation(theta, omega)
    except VddoError as e:
        t.fail("file", " ".join(str(e).split()))
    N = Normalisation
    norm = N(
        t.get("alpha_theta", float, default=d.alpha_theta, check=positive),
        t.get("alpha_omega", float, default=d.alpha_omega, check=positive),
        t.get("theta_c", float, default=d.theta_c),
        t.get("omega_c", float, default=d.omega_c),
    )
    t.done()
    try:
        o = fit_fourier(theta, omega, None if order == "auto" else order, norm)
    except VddoError as e:
        t.fail("file", f"{spec}: {' '.join(str(e).split())}")
    if notes is not None and o.fit is not None:
        notes.append(f"[orbit] fitted to {spec!r} ({what}): {o.fit.describe()}")
    return o


def law(t: Table, orbit: Orbit) -> PhaseLaw:
    kind = t.get("type", str, choices=tuple(LAWS))
    gain = Gain(
        t.get(
            "K_omega",
            float,
            default=default_K_omega(orbit),
            check=positive,
            desc="a gain > 0 [1/s]",
        ),
        t.get("gain", str, default=default_of(Gain, "kind"), choices=("omega_squared", "constant")),
    )
    if kind == "zda":
        law: PhaseLaw = ZDAVDDO(
            orbit,
            gain,
            t.get("w_F", float, default=default_of(ZDAVDDO, "w_F"), check=positive),
            t.get("u0", float, default=orbit_acceleration(orbit)),
        )
    elif kind == "vddo_ir":
        law = VDDOIR(
            orbit, gain, t.get("w_u", float, default=default_of(VDDOIR, "w_u"), check=positive)
        )
    else:
        law = VDDO(orbit, gain)
    t.done()
    return law
