"""Masuya's letter, Sec. V-C, in simulation: a person stops the robot four times.

``examples/vertical1_human_interaction.toml``: ``vertical_1dof`` with viscous + Coulomb friction
in the plant, an identified (imperfect) Î = 0.95 I and b̂ = 0.8 b in the controller, velocity
noise, the spiric section, P-SW with K_ω = 200 s⁻¹, 30 s, holds at 5.0–7.3, 12.4–13.6,
19.4–21.4 and 25.5–26.8 s. The twin runs VDDO-IR (w_u = 0.01) through the same holds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vddo import scenario
from vddo.control import logs
from vddo.sim.trajectory import Trajectory

NAME = "vertical1_human_interaction"
RECOVERED = 0.05  # |ξ| below which the robot is back on the orbit


@dataclass
class Run:
    label: str
    sc: scenario.Scenario
    traj: Trajectory

    @property
    def holds(self):
        return [(h.t_start, h.t_end) for h in self.sc.simulator.plant.holds]


def run() -> dict[str, Run]:
    """P-SW as in the letter, and the VDDO-IR twin started on the orbit (θ̄ = 0, ω̄ = 1)."""
    out = {}
    sc = scenario.load(NAME)
    out["P-SW"] = Run("P-SW", sc, sc.run())
    orbit = sc.raw["joint_orbit"][0]["orbit"]
    ir = scenario.load(
        NAME,
        overrides={
            "joint_orbit": [
                {
                    "joint": "joint1",
                    "orbit": orbit,
                    "law": {"type": "vddo_ir", "K_omega": 200.0, "w_u": 0.01},
                }
            ],
            "simulation": {"v0": [1.0 / orbit["alpha_omega"]]},
        },
    )
    out["VDDO-IR"] = Run("VDDO-IR", ir, ir.run())
    return out


def after_release(r: Run) -> list[dict]:
    """Per hold: |ξ| at the release, time to stay below RECOVERED until the next hold (NaN if
    it never does), largest |ω| in the second after the release, largest |ω| while held."""
    t, tr = r.traj.t_ticks, r.traj
    xi = np.abs(tr.logs[logs.XI][:, 0])
    om = np.abs(tr.v[:-1, 0])
    holds = r.holds
    rows = []
    for i, (t0, t1) in enumerate(holds):
        t_next = holds[i + 1][0] if i + 1 < len(holds) else t[-1]
        win = (t >= t1) & (t < t_next)
        bad = np.nonzero(xi[win] > RECOVERED)[0]
        if len(bad) == 0:
            rec = 0.0
        elif bad[-1] == win.sum() - 1:
            rec = float("nan")
        else:
            rec = float(t[win][bad[-1] + 1] - t1)
        rows.append(
            {
                "release_s": t1,
                "xi_at_release": float(xi[np.searchsorted(t, t1)]),
                "recovery_s": rec,
                "max_omega_1s_after": float(om[(t >= t1) & (t < t1 + 1.0)].max()),
                "max_omega_held": float(om[(t >= t0 + 0.1) & (t < t1)].max()),
            }
        )
    return rows


def table(res: dict[str, Run]) -> str:
    lines = [
        f"{'law':8s}{'release [s]':>12s}{'|ξ| then':>10s}{'back in [s]':>12s}"
        f"{'max|ω| 1 s after':>18s}{'max|ω| held':>13s}"
    ]
    for label, r in res.items():
        for row in after_release(r):
            lines.append(
                f"{label:8s}{row['release_s']:12.1f}{row['xi_at_release']:10.3f}"
                f"{row['recovery_s']:12.3f}{row['max_omega_1s_after']:18.3f}"
                f"{row['max_omega_held']:13.4f}"
            )
    return "\n".join(lines)


def figures(res: dict[str, Run], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vddo.viz.figures import save_figure

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    r = res["P-SW"]
    t, tr = r.traj.t_ticks, r.traj
    orbit = r.sc.orbits[0]
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    ax[0].plot(t, orbit.norm.theta_bar(tr.q[:-1, 0]), lw=0.8)
    ax[0].set_ylabel(r"$\bar\theta$")
    ax[1].plot(t, tr.logs[logs.XI][:, 0], lw=0.8)
    ax[1].set_ylabel(r"$\xi$")
    ax[1].set_ylim(-1.5, 3)
    ax[2].plot(t, tr.logs[logs.U][:, 0], lw=0.8)
    ax[2].set_ylabel(r"$u$ [rad/s²]")
    ax[2].set_xlabel("t [s]")
    for a in ax:
        for t0, t1 in r.holds:
            a.axvspan(t0, t1, color="0.85", zorder=0)
        a.grid(alpha=0.3)
    fig.suptitle("P-SW with human interaction (grey: robot held), like the letter's Fig. 12")
    fig.tight_layout()
    paths.append(save_figure(fig, out / "zda_interaction_psw.png", dpi=100))
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for a, (label, rr) in zip(ax, res.items(), strict=True):
        tt = rr.traj.t_ticks
        a.plot(tt, rr.sc.orbits[0].norm.omega_bar(rr.traj.v[:-1, 0]), lw=0.8)
        for t0, t1 in rr.holds:
            a.axvspan(t0, t1, color="0.85", zorder=0)
        a.set_ylabel(r"$\bar\omega$")
        a.set_title(label, fontsize=9)
        a.grid(alpha=0.3)
    ax[-1].set_xlabel("t [s]")
    fig.suptitle("after each release P-SW restarts; VDDO-IR stopped at ω = 0 stays stopped")
    fig.tight_layout()
    paths.append(save_figure(fig, out / "zda_interaction_restart.png", dpi=100))
    return paths
