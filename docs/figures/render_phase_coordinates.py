"""Render docs/figures/phase_coordinates_antiphase.png from a run of the
planar3_two_joints_antiphase example: both joints' phase portraits, the phase difference
φ₂ − φ₁ going to π, and its error against the phase model tan(e/2) ∝ exp(−2κt)
(docs/phase_coordinates.md). Run: python docs/figures/render_phase_coordinates.py"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vddo import scenario
from vddo.phase.coupling import wrap

OUT = Path(__file__).with_name("phase_coordinates_antiphase.png")


def main() -> None:
    sc = scenario.load("planar3_two_joints_antiphase")
    tr = sc.run()
    summary = sc.summarize(tr)
    t, L = tr.t_ticks, tr.logs
    cp = sc.controller.nullspace.coupling
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.6))
    c = np.linspace(0, 2 * np.pi, 400)
    ax[0].plot(np.cos(c), np.sin(c), color="0.75", lw=5, label="desired orbit (each joint)")
    for i, (o, name, col) in enumerate(
        zip(sc.orbits, sc.orbit_coordinates, ("C0", "C3"), strict=True)
    ):
        tb, wb = o.norm.theta_bar(L["s"][:, i]), o.norm.omega_bar(L["s_dot"][:, i])
        ax[0].plot(tb, wb, color=col, lw=0.9, label=name)
        ax[0].plot(tb[0], wb[0], "o", color=col, ms=7, mec="k", zorder=5)
    ax[0].set(xlabel=r"$\bar\theta = 2\,q_i$", ylabel=r"$\bar\omega = \dot q_i$", aspect="equal")
    ax[0].set_title("phase portraits (dots: start)")
    ax[0].legend(loc="center", bbox_to_anchor=(0.45, 0.62), fontsize=8)
    d = L["phase_difference"][:, 0]
    ax[1].plot(t, np.mod(d, 2 * np.pi), color="C2", lw=1.2, label=r"$\varphi_2 - \varphi_1$")
    ax[1].axhline(np.pi, color="k", ls="--", lw=0.8, label=r"offset $\pi$")
    ax[1].set(xlabel="t [s]", ylabel="rad (mod 2π)", title="phase difference of the pair")
    ax[1].legend(fontsize=8)
    e = L["phase_error"][:, 0]
    t0 = 1.0
    k0 = int(round(t0 / sc.simulator.dt))
    model = 2 * np.arctan(np.tan(abs(e[k0]) / 2) * np.exp(-2 * cp.gain * (t - t0)))
    ax[2].semilogy(t, np.abs(wrap(e)), color="C2", lw=1.2, label="measured |e|")
    ax[2].semilogy(t[k0:], model[k0:], "k--", lw=0.9, label=r"phase model, rate $2\kappa$ = 2/s")
    ax[2].set(xlabel="t [s]", ylabel="rad", title=r"phase error $e = \varphi_2 - \varphi_1 - \pi$")
    ax[2].set_ylim(1e-6, 5)
    ax[2].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    d0, d1 = (x["orbit_distance_rms"] for x in summary["orbit_distances"])
    fig.suptitle(
        f"{sc.name}: {summary['verdict']} — orbit distance {d0:.2g} (joint 1), {d1:.2g} "
        f"(joint 2), phase error RMS {summary['phase_error_rms']:.2g} rad over the last 2 s"
    )
    fig.tight_layout()
    fig.savefig(OUT, dpi=110)
    print(OUT)


if __name__ == "__main__":
    main()
