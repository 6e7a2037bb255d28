"""The letter's Table II as a sweep: each of the 375 trials is one scenario run.

The batch in :mod:`vddo.reproduce.zda_letter` advances all trials together with the exact
held-acceleration step; here every trial is a full ``vddo run`` of one scenario (``vertical_1dof``
with a ``[[joint_orbit]]``, computed torque τ = M u, RK4 under a 2 ms zero-order hold — exact for
the constant acceleration of a gravity-free joint), varied over ``joint_orbit[0]`` (the 15
orbit × controller tables) and the start ``simulation.q0[0]``, ``simulation.v0[0]``. Run it with
``vddo reproduce zda-letter --sweep`` (on Dask, like ``vddo sweep``); the table is aggregated from
the rows' summaries and equals the batch's.

Metric mapping: a trial's mean ξ² over the last 2 s is its ``orbit_rmse``². The batch's window
holds the states at t = 3.0 … 5.0 s; a run logs ξ at its ticks t_k = k ΔT < t_final, so the runs
go one tick past 5 s (``t_final`` = 5.002 s) to log the same 1001 states. A trial is incomputable
when its run stopped at an incomputable tick (``incomputable = "stop"``, the batch freezes it),
and still when its state never moved (``state_moved`` false). A run that diverged counts as
incomputable too: in the batch a diverging trial overflows to ±inf/NaN, where its law is
incomputable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vddo.reproduce.zda_letter import CONTROLLERS, DT, GRID, NORM, ORBIT_NAMES, T_FINAL

ORBIT_TABLES = {
    "circle": {"type": "circle", "a": 1.0, "b": 1.0},
    "superellipse": {"type": "superellipse", "n": 4.0},
    "spiric": {"type": "spiric", "C1": 1.21, "C2": 1.0, "C3": 1.0},
}
K_OMEGA = {"circle": 10.0, "superellipse": 10.0, "spiric": 100.0}
LAW_TABLES = {  # Table I
    "P-SW": {"type": "zda", "w_F": 0.01, "u0": 50.0},
    "P-LW": {"type": "zda", "w_F": 1.0, "u0": 50.0},
    "P-WO": {"type": "zda", "w_F": 0.01, "u0": 0.0},
    "VDDO": {"type": "vddo"},
    "VDDO-IR": {"type": "vddo_ir", "w_u": 0.01},
}

SCENARIO = f"""\
name = "zda_letter_trial"
description = "one trial of the letter's Table II: vertical_1dof, ideal plant, ZOH {DT * 1e3:g} ms"

[robot]
name = "vertical_1dof"

[[joint_orbit]]
joint = "joint1"
orbit = {{ type = "circle" }}
law = {{ type = "zda" }}

[simulation]
dt = {DT!r}
t_final = {T_FINAL + DT!r}
incomputable = "stop"
saturate = false   # the ideal plant M1: no torque limit
q0 = [0.0]
v0 = [0.0]
"""


def joint_orbit(orbit: str, controller: str) -> dict:
    """The ``[[joint_orbit]]`` table of one (orbit, controller) set."""
    norm = {"alpha_theta": NORM.alpha_theta, "alpha_omega": NORM.alpha_omega}
    return {
        "joint": "joint1",
        "orbit": {**ORBIT_TABLES[orbit], **norm},
        "law": {**LAW_TABLES[controller], "K_omega": K_OMEGA[orbit]},
    }


def points() -> tuple[list[dict], list[tuple[str, str]]]:
    """The 375 points (orbit major, then controller, then θ̄₀, then ω̄₀ as the batch) and the
    (orbit, controller) of each."""
    pts, sets = [], []
    for o in ORBIT_NAMES:
        for c in CONTROLLERS:
            for tb in GRID:
                for wb in GRID:
                    pts.append(
                        {
                            "joint_orbit[0]": joint_orbit(o, c),
                            "simulation.q0[0]": float(NORM.theta(tb)),
                            "simulation.v0[0]": float(NORM.omega(wb)),
                        }
                    )
                    sets.append((o, c))
    return pts, sets


@dataclass
class SweepCell:
    """One (orbit, controller) set of the table, from its 25 rows."""

    e_W: float
    e_WO: float
    incomputable: int
    still: int

    def as_json(self) -> dict:
        def num(x):
            return None if not math.isfinite(x) else x

        return {
            "e_W": num(self.e_W),
            "e_WO": num(self.e_WO),
            "incomputable": self.incomputable,
            "still": self.still,
        }


def _f(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _moved(x) -> bool:
    return x is True or str(x).lower() == "true"


def _stopped(row) -> bool:
    v = row.get("stopped_incomputable_at")
    return v is not None and v != "" and math.isfinite(_f(v))


def table_from_rows(rows: list[dict], sets: list[tuple[str, str]]) -> dict:
    """{orbit: {controller: SweepCell}} from the sweep's rows (by id; as returned by
    :func:`vddo.analysis.sweep.sweep`, fresh or read back from results.csv), aggregated as
    M10: e = sqrt(mean over the set of orbit_rmse²). Prints with
    :func:`vddo.reproduce.zda_letter.table`."""
    acc: dict = {o: {c: ([], [], 0, 0) for c in CONTROLLERS} for o in ORBIT_NAMES}
    for row in rows:
        o, c = sets[int(row["id"])]
        W, WO, inc, still = acc[o][c]
        if _stopped(row) or row.get("verdict") in ("incomputable", "diverged", "error"):
            inc += 1
        else:
            r2 = _f(row.get("orbit_rmse")) ** 2
            W.append(r2)
            if _moved(row.get("state_moved")):
                WO.append(r2)
            else:
                still += 1
        acc[o][c] = (W, WO, inc, still)

    def rms(v):
        return math.sqrt(sum(v) / len(v)) if v else math.nan

    return {
        o: {c: SweepCell(rms(W), rms(WO), inc, still) for c, (W, WO, inc, still) in acc[o].items()}
        for o in ORBIT_NAMES
    }
