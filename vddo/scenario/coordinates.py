"""[nullspace] type = "phase" with [[nullspace.coordinates]]: k phase coordinates, each with its
own orbit and law, on the submanifold of n − k constraint rows, and the optional
[nullspace.coupling] between them (docs/phase_coordinates.md)."""

from __future__ import annotations

from collections import deque

import numpy as np
import pinocchio as pin

from vddo.control.coordinates import PhaseCoordinatesLaw
from vddo.exceptions import ConfigError, VddoError
from vddo.model import Robot
from vddo.phase.coupling import PhaseCoupling
from vddo.phase.orbits import Orbit
from vddo.scenario import readers, starts
from vddo.scenario.table import Table, default_of, positive
from vddo.task.coordinates import PhaseCoordinateMap
from vddo.task.projection import project
from vddo.task.state import TaskState
from vddo.task.terms import ConstraintTerm, JointOffset


def given(top: Table) -> bool:
    """Whether the scenario asks for k phase coordinates ([[nullspace.coordinates]])."""
    nt = top.data.get("nullspace")
    return isinstance(nt, dict) and "coordinates" in nt


def phase_coordinates(
    top: Table, robot: Robot, terms: list[ConstraintTerm], s, orbits: list, coords: list
) -> tuple[PhaseCoordinateMap, PhaseCoordinatesLaw, np.ndarray]:
    """(the map, the law, q* the start projected on the submanifold) of [nullspace] with
    [[nullspace.coordinates]]; ``orbits`` and ``coords`` get one entry per coordinate, ``s``
    (the [simulation] read) its default start and notes."""
    nt = top.table("nullspace")
    nt.get("type", str, choices=("phase",), desc='"phase" (k phase coordinates)')
    if nt.has("coordinate"):
        nt.fail(
            "coordinate",
            "give coordinate (one, with [orbit] and [law]) or "
            "[[nullspace.coordinates]] (each with its orbit and law), not both",
        )
    for key in ("orbit", "law"):
        if top.has(key):
            top.fail(
                key,
                "with [[nullspace.coordinates]] each coordinate has its own orbit and "
                "law: move it into the coordinates' tables",
            )
    cts = nt.tables("coordinates")
    n, k, m = robot.nv, len(cts), sum(t.dim for t in terms)
    if k < 2:
        nt.fail(
            "coordinates",
            "one phase coordinate is [nullspace] coordinate with [orbit] and "
            "[law]; [[nullspace.coordinates]] is for two or more",
        )
    if k >= n:
        nt.fail(
            "coordinates",
            f"{k} phase coordinates on robot {robot.name!r} (n = {n}) leave "
            "no constraint row; the task layer needs at least one (k ≤ n − 1): per-joint "
            "orbits, uncoupled, are [[joint_orbit]]",
        )
    if m != n - k:
        where = "constraint" if terms else "nullspace"
        top.fail(
            where,
            f"{k} phase coordinates on robot {robot.name!r} (n = {n}) need "
            f"n − k = {n - k} constraint rows; [[constraint]] gives {m}",
        )
    cterms = [readers.term(ct.table("coordinate"), robot, target_key=False) for ct in cts]
    try:
        cmap = PhaseCoordinateMap(robot, terms, cterms)
    except ConfigError as e:
        nt.fail("coordinates", " ".join(str(e).split()))
    try:  # the home posture: q_default projected on the submanifold (the orbits' centres)
        q_home = project(cmap, robot.q_default)
    except VddoError as e:
        if not s.q0_given:
            top.fail(
                "constraint",
                "the home posture q_default cannot be projected on the "
                f"submanifold: {' '.join(str(e).split())}; give [simulation] q0",
            )
        q_home = None
    laws = []
    for ct, c in zip(cts, cterms, strict=True):
        home = starts.value(c, robot, q_home) if q_home is not None else None
        joint = isinstance(c, JointOffset) and not c.continuous
        lim = readers.q_limits(robot, c.iq) if joint else None
        orbit = readers.orbit(ct.table("orbit"), home, s.notes, lim)
        laws.append(readers.law(ct.table("law"), orbit))
        ct.done()
        orbits.append(orbit)
        coords.append(c.name.removesuffix(" - 0"))  # its target is unused
    coupling = _coupling(nt.table("coupling", default=None), orbits)
    nt.done()
    if not s.q0_given and not s.v0_given:  # no start given: on each orbit at rest, in step
        q = _on_orbits(cmap, q_home, _rest_phases(coupling, k), orbits)
        if q is not None:
            s.q0 = q
            s.notes.append(
                "q0 = the home posture with each phase coordinate at its orbit's point at rest "
                f"(the coupling's offsets rounded to 0 or π): {np.round(q, 4)}"
            )
    try:
        q_star = project(cmap, s.q0)
    except VddoError as e:
        top.table("simulation").fail("q0", str(e))
    s.notes.append(f"{k} phase coordinates ({', '.join(coords[-k:])})")
    return cmap, PhaseCoordinatesLaw(cmap, laws, coupling), q_star


def _coupling(ct: Table | None, orbits: list[Orbit]) -> PhaseCoupling | None:
    """[nullspace.coupling]: pairs, phase_offset [rad], gain [1/s] (PhaseCoupling's defaults)."""
    if ct is None:
        return None
    P = PhaseCoupling
    pairs = ct.get("pairs", list, default=default_of(P, "pairs"), desc="an array of [i, j]")
    off = ct.get("phase_offset", "num_or_vector", default=default_of(P, "phase_offset"))
    gain = ct.get("gain", float, default=default_of(P, "gain"), check=positive)
    ct.done()
    if pairs is not None and not all(isinstance(p, list) for p in pairs):
        ct.fail("pairs", "must be an array of [i, j] index pairs (0-based)")
    try:
        return PhaseCoupling(orbits, pairs, off, gain)
    except ConfigError as e:
        key = (
            "phase_offset" if "phase_offset" in str(e) else "gain" if "gain" in str(e) else "pairs"
        )
        ct.fail(key, " ".join(str(e).split()))
    return None  # not reached: fail raises


def _rest_phases(coupling: PhaseCoupling | None, k: int) -> list[float]:
    """A phase 0 or π per coordinate: 0 for the first, then along the pairs φ_j ≈ φ_i + Δ
    rounded to the nearer point at rest (the in-step start of each coupled pair)."""
    phi = [0.0] * k
    if coupling is None:
        return phi
    seen, todo = {0}, deque([0])
    while todo:
        i = todo.popleft()
        for (a, b), d in zip(coupling.pairs, coupling.phase_offset, strict=True):
            for src, dst, sign in ((a, b, 1.0), (b, a, -1.0)):
                if src == i and dst not in seen:
                    phi[dst] = 0.0 if np.cos(phi[src] + sign * d) >= 0 else np.pi
                    seen.add(dst)
                    todo.append(dst)
    return phi


def _on_orbits(cmap: PhaseCoordinateMap, q_home, phases, orbits) -> np.ndarray | None:
    """q with x(q) = 0 and each coordinate at its orbit's point at rest of phase 0 (largest θ̄)
    or π (smallest), by Gauss–Newton steps on [x; s − s*] from the home posture; None where
    the home posture is unknown or the point cannot be reached."""
    if q_home is None:
        return None
    target = np.array(
        [starts.orbit_start(o, largest=p == 0.0) for o, p in zip(orbits, phases, strict=True)]
    )
    model, ts, q = cmap.robot.model, TaskState(cmap), np.array(q_home, float)
    zero = np.zeros(model.nv)
    for _ in range(100):
        st = ts.update(q, zero)
        r = np.r_[st.x, st.s - target]
        if np.abs(r).max() < 1e-12:
            return q
        step = np.linalg.lstsq(np.vstack([st.J, st.S]), r, rcond=None)[0]
        q = pin.integrate(model, q, -min(1.0, 0.5 / max(np.abs(step).max(), 1e-300)) * step)
    return None
