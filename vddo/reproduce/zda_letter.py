"""Masuya's letter, Section IV: five controllers × three orbits × 25 initial states.

Setup exactly as the letter: ideal plant M1 (``vertical_1dof`` with τ = Î·u, Î = I, no friction),
ΔT = 2 ms with zero-order hold, t_f = 5 s, α_θ = 1 rad⁻¹, α_ω = 0.2 s/rad, θ_c = ω_c = 0,
θ̄₀, ω̄₀ ∈ {−2, −1, 0, 1, 2}; gains K = K_ω(α_ω ω)² with K_ω = 10 (circle, super-ellipse n = 4)
and 100 s⁻¹ (spiric C₁ = 1.21, C₂ = C₃ = 1); Table I's controllers.

RMSE (M10): per trial the mean of ξ² over the last 2 s; averaged over a set; square root.
A_W: computable trials (moving or still); A_WO: computable trials that move. A trial that becomes
incomputable is counted apart and is in neither set.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from vddo.model import Robot
from vddo.phase.laws import VDDO, VDDOIR, ZDAVDDO, Gain, PhaseLaw
from vddo.phase.orbits import Ellipse, Normalisation, Orbit, SpiricSection, SuperEllipse
from vddo.sim.metrics import final_window, orbit_rmse_batch
from vddo.sim.phase_batch import PhaseBatch, one_dof_inertia, simulate_phase_batch

DT = 0.002
T_FINAL = 5.0
NORM = Normalisation(alpha_theta=1.0, alpha_omega=0.2, theta_c=0.0, omega_c=0.0)
GRID = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
CONTROLLERS = ("P-SW", "P-LW", "P-WO", "VDDO", "VDDO-IR")
ORBIT_NAMES = ("circle", "superellipse", "spiric")


def orbits() -> dict[str, tuple[Orbit, Gain]]:
    """The letter's three orbits with their gains."""
    return {
        "circle": (Ellipse(1.0, 1.0, norm=NORM), Gain(10.0)),
        "superellipse": (SuperEllipse(4.0, norm=NORM), Gain(10.0)),
        "spiric": (SpiricSection(1.21, 1.0, 1.0, norm=NORM), Gain(100.0)),
    }


def make_law(name: str, orbit: Orbit, gain: Gain) -> PhaseLaw:
    """Table I."""
    return {
        "P-SW": lambda: ZDAVDDO(orbit, gain, w_F=0.01, u0=50.0),
        "P-LW": lambda: ZDAVDDO(orbit, gain, w_F=1.0, u0=50.0),
        "P-WO": lambda: ZDAVDDO(orbit, gain, w_F=0.01, u0=0.0),
        "VDDO": lambda: VDDO(orbit, gain),
        "VDDO-IR": lambda: VDDOIR(orbit, gain, w_u=0.01),
    }[name]()


def initial_states() -> tuple[np.ndarray, np.ndarray]:
    """(θ₀, ω₀) physical, 25 trials, θ̄₀ major."""
    TB, WB = np.meshgrid(GRID, GRID, indexing="ij")
    return NORM.theta(TB.ravel()), NORM.omega(WB.ravel())


@dataclass
class Cell:
    orbit: str
    controller: str
    batch: PhaseBatch
    xi: np.ndarray  # ξ at the states, (K+1)×B, NaN after incomputable
    e_W: float
    e_WO: float
    incomputable: int
    incomputable_from_start: int
    still: int

    def as_json(self) -> dict:
        return {
            "e_W": _num(self.e_W),
            "e_WO": _num(self.e_WO),
            "incomputable": self.incomputable,
            "still": self.still,
        }


def _num(x):
    return None if not np.isfinite(x) else float(x)


def run(robot: Robot | None = None, backend: str = "auto") -> dict[str, dict[str, Cell]]:
    """All 375 trials, advanced together in one batch (``backend`` of
    :func:`~vddo.sim.simulate_phase_batch`)."""
    robot = robot or Robot.load("vertical_1dof")
    th0, om0 = initial_states()
    pairs = [(o, c) for o in ORBIT_NAMES for c in CONTROLLERS]
    orb = orbits()
    laws = [make_law(c, *orb[o]) for o, c in pairs]
    batches = simulate_phase_batch(laws, th0, om0, robot, dt=DT, t_final=T_FINAL, backend=backend)
    out: dict[str, dict[str, Cell]] = {o: {} for o in ORBIT_NAMES}
    for (oname, cname), b in zip(pairs, batches, strict=True):
        with np.errstate(over="ignore", invalid="ignore"):  # the diverged VDDO trials
            xi = orb[oname][0].xi(b.theta, b.omega)
        still, comp = b.still, b.computable
        out[oname][cname] = Cell(
            oname,
            cname,
            b,
            xi,
            orbit_rmse_batch(b.t, xi, comp, window=2.0),
            orbit_rmse_batch(b.t, xi, comp & ~still, window=2.0),
            incomputable=int((~comp).sum()),
            incomputable_from_start=int((b.incomputable_at == 0).sum()),
            still=int(still.sum()),
        )
    return out


@dataclass
class Basin:
    """Per-trial outcome on an n × n grid of starts (θ̄₀, ω̄₀) ∈ [−2, 2]² of one set.

    grid: (n,) the θ̄₀ and ω̄₀ values; rmse: (n, n) per-trial sqrt(mean ξ² over the last 2 s)
    [-], NaN where the trial became incomputable; incomputable_at: (n, n) tick index or −1;
    indexed [θ̄₀, ω̄₀].
    """

    grid: np.ndarray
    rmse: np.ndarray
    incomputable_at: np.ndarray


def basins(n: int = 41, backend: str = "auto") -> dict[str, dict[str, Basin]]:
    """The letter's set-up from n × n starts per orbit and controller (the 25 of Table II are
    the n = 5 grid; an odd n ≥ 5 with (n − 1) divisible by 4 contains them)."""
    robot = Robot.load("vertical_1dof")
    g = np.linspace(-2.0, 2.0, n)
    TB, WB = np.meshgrid(g, g, indexing="ij")
    th0, om0 = NORM.theta(TB.ravel()), NORM.omega(WB.ravel())
    pairs = [(o, c) for o in ORBIT_NAMES for c in CONTROLLERS]
    orb = orbits()
    laws = [make_law(c, *orb[o]) for o, c in pairs]
    batches = simulate_phase_batch(laws, th0, om0, robot, dt=DT, t_final=T_FINAL, backend=backend)
    out: dict[str, dict[str, Basin]] = {o: {} for o in ORBIT_NAMES}
    w = final_window(batches[0].t, 2.0)
    for (oname, cname), b in zip(pairs, batches, strict=True):
        with np.errstate(over="ignore", invalid="ignore"):
            xi = orb[oname][0].xi(b.theta[w], b.omega[w])
            r = np.sqrt(np.mean(xi * xi, axis=0))
        r[~b.computable] = np.nan
        out[oname][cname] = Basin(g, r.reshape(n, n), b.incomputable_at.reshape(n, n))
    return out


def table(results) -> str:
    """Table II layout: rows controllers, columns e_W, e_WO per orbit, plus counts."""
    head = f"{'':8s}" + "".join(f"{o:>30s}" for o in ORBIT_NAMES)
    sub = f"{'':8s}" + "".join(
        f"{'e_W':>9s}{'e_WO':>9s}{'inc':>6s}{'still':>6s}" for _ in ORBIT_NAMES
    )
    lines = [head, sub]
    for c in CONTROLLERS:
        row = f"{c:8s}"
        for o in ORBIT_NAMES:
            cell = results[o][c]
            row += f"{_fmt(cell.e_W):>9s}{_fmt(cell.e_WO):>9s}{cell.incomputable:6d}{cell.still:6d}"
        lines.append(row)
    return "\n".join(lines)


def _fmt(x):
    return "   -" if not np.isfinite(x) else f"{x:.4f}"


def as_json(results) -> dict:
    return {o: {c: results[o][c].as_json() for c in CONTROLLERS} for o in ORBIT_NAMES}


def timed_run(backend: str = "auto") -> tuple[dict, float]:
    t0 = time.perf_counter()
    res = run(backend=backend)
    return res, time.perf_counter() - t0


def loop_reference(orbit_name: str = "spiric", controller: str = "P-SW"):
    """One set (25 trials) as a plain per-trial Python loop of the same arithmetic (the law
    called on floats, the exact held-acceleration step) — the baseline of
    ``zda_letter_batch_speedup``. Returns (seconds, final θ per trial, final ω per trial)."""
    robot = Robot.load("vertical_1dof")
    I = one_dof_inertia(robot)
    orbit, gain = orbits()[orbit_name]
    law = make_law(controller, orbit, gain)
    th0, om0 = initial_states()
    K = round(T_FINAL / DT)
    th_end, om_end = np.full(th0.size, np.nan), np.full(th0.size, np.nan)
    t0 = time.perf_counter()
    for i in range(th0.size):
        th, om = float(th0[i]), float(om0[i])
        u_prev = law.initial_input() if law.has_memory else None
        for _ in range(K):
            u, ok = law.u_masked(th, om, u_prev)
            if not ok:
                break
            u = float(u)
            a = I * u / I
            th = th + DT * om + 0.5 * DT * DT * a
            om = om + DT * a
            if u_prev is not None:
                u_prev = u
        else:
            th_end[i], om_end[i] = th, om
    return time.perf_counter() - t0, th_end, om_end
