"""``vddo analyze``: run a scenario to steady state and measure its limit cycle."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vddo.analysis.floquet import convergence_time, floquet, period, section
from vddo.control import logs
from vddo.scenario import Scenario
from vddo.sim.metrics import Criteria


def analyze(sc: Scenario, t_final: float | None = None, steps=(1e-5, 1e-6)) -> dict:
    """Period (section crossings), amplitudes, convergence time, Floquet multipliers at the last
    section crossing of a run of ``t_final`` (default the scenario's) seconds."""
    tr = sc.run(t_final=t_final)
    summ = sc.summarize(tr)
    sec = section(tr)
    T = period(sec)
    t = tr.t_ticks
    keep = t >= t[-1] / 2
    out: dict = {
        "verdict": summ["verdict"],
        "section": {"coordinate": sec.name, "level": sec.level, "crossings": len(sec.times)},
        "period": T,
        "amplitudes": (0.5 * np.ptp(tr.q[: len(t)][keep], axis=0)).tolist(),
        "convergence_time": convergence_time(tr, Criteria(), sc.orbits, sc.H_d),
    }
    if logs.S in tr.logs:
        s = tr.logs[logs.S].reshape(len(t), -1)[:, 0]
        out["phase_amplitude"] = float(0.5 * np.nanmax(s[keep]) - 0.5 * np.nanmin(s[keep]))
    if T is None:
        out.update(multipliers=None, stable=None, max_nontrivial_modulus=None)
        return {**out, "_trajectory": tr, "_section": sec}
    k = int(sec.ticks[-1])
    fl = floquet(sc, tr.q[k].copy(), tr.v[k].copy(), T, steps)
    out.update(
        multipliers=[[float(z.real), float(z.imag)] for z in fl.multipliers],
        max_nontrivial_modulus=fl.max_nontrivial_modulus,
        stable=fl.stable,
        trivial_multiplier_error=fl.trivial_error,
        step_sizes=list(fl.step_sizes),
        step_agreement=fl.step_agreement,
        map="stroboscopic (round(T/ΔT) ticks)" if sc.controller.sampled else "time-T flow",
    )
    return {**out, "_trajectory": tr, "_section": sec, "_floquet": fl}


def figures(res: dict, sc: Scenario, out: Path) -> list[Path]:
    """Multipliers in the complex plane with the unit circle; the converged orbit in the phase
    plane with the section; error decay on a log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vddo.viz.figures import save_figure

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    tr, sec = res["_trajectory"], res["_section"]
    t = tr.t_ticks
    stable = res.get("stable")
    head = f"{sc.name}: " + (
        "stable orbit" if stable else "unstable orbit" if stable is not None else "no verdict"
    )
    coord = sc.orbit_coordinates[0] if sc.orbit_coordinates else "θ"
    if res.get("multipliers"):
        z = np.array([complex(*m) for m in res["multipliers"]])
        fig, ax = plt.subplots(figsize=(4.6, 4.6))
        th = np.linspace(0, 2 * np.pi, 400)
        ax.plot(np.cos(th), np.sin(th), "k", lw=0.8, label="unit circle")
        ax.plot(z.real, z.imag, "o", color="tab:red", ms=5, label="multipliers")
        ax.set_aspect("equal")
        ax.set_xlabel("Re λ")
        ax.set_ylabel("Im λ")
        ax.set_title(
            f"Floquet multipliers (max nontrivial |λ| = {res['max_nontrivial_modulus']:.3g})",
            fontsize=9,
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower left", framealpha=0.7)  # the multipliers sit near 0, 1
        fig.suptitle(head, fontsize=10)
        fig.tight_layout()
        paths.append(save_figure(fig, out / "floquet_multipliers.png"))
    fig, ax = plt.subplots(figsize=(5, 4.4))
    if logs.S in tr.logs:
        y, yd = (
            tr.logs[logs.S].reshape(len(t), -1)[:, 0],
            tr.logs[logs.S_DOT].reshape(len(t), -1)[:, 0],
        )
        ax.set_xlabel(f"θ = {coord} [rad or m]")
        ax.set_ylabel("ω = θ̇ [rad/s or m/s]")
    else:
        j = int(sec.name[2:-1]) if sec.name.startswith("q[") else 0
        y, yd = tr.q[: len(t), j], tr.v[: len(t), j]
        ax.set_xlabel(f"{sec.name} [rad or m]")
        ax.set_ylabel(f"v[{j}] [rad/s or m/s]")
    keep = t >= t[-1] / 2
    ax.plot(y, yd, color="0.7", lw=0.6, label="transient")
    ax.plot(y[keep], yd[keep], color="tab:red", lw=1.0, label="converged orbit")
    ax.axvline(sec.level, color="tab:blue", lw=1.0, ls="--", label=f"section {sec.name}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("the orbit and its Poincaré section", fontsize=9)
    fig.suptitle(head, fontsize=10)
    fig.tight_layout()
    paths.append(save_figure(fig, out / "orbit_section.png"))
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for key, label in (
        (logs.XI, "orbit error |ξ| [1]"),
        (logs.H_TILDE, "|H − H_d| [J]"),
        (logs.X, "largest constraint error max |x_i| [m or rad]"),
    ):
        if key in tr.logs:
            e = np.abs(tr.logs[key].reshape(len(t), -1)).max(axis=1)
            ax.semilogy(t, np.maximum(e, 1e-300), lw=0.8, label=label)
    if res.get("convergence_time") is not None:
        ax.axvline(res["convergence_time"], color="k", ls=":", lw=1, label="converged")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("error")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{head}: the errors' decay", fontsize=9)
    fig.tight_layout()
    paths.append(save_figure(fig, out / "error_decay.png"))
    return paths
