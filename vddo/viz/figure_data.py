"""What a run's figures draw, as arrays and strings: computed where the run is (it needs the
scenario's robot and constraint terms, but no matplotlib), drawn by :mod:`vddo.viz.figures`,
in this process or in a :class:`vddo.viz.drawer.Drawer` process that imported matplotlib while
the run went on."""

from __future__ import annotations

from vddo.control import logs
from vddo.sim.trajectory import Trajectory

# θ̄, ω̄ and θ̇ as a letter and its combining mark (U+0304 macron, U+0307 dot above)
THETA_BAR, OMEGA_BAR, THETA_DOT = "θ\u0304", "ω\u0304", "θ\u0307"


def title(tr: Trajectory, summary: dict | None = None, scenario=None) -> str:
    """ "<scenario>: <verdict> (<the number it rests on>)" — what the run is and how it went."""
    name = getattr(scenario, "name", None) or tr.meta.get("scenario") or "run"
    if not summary:
        return str(name)
    verdict = str(summary.get("verdict", "?"))
    facts = []
    for key, what, unit in (
        ("orbit_distance_rms", "orbit distance rms", ""),
        ("energy_error_relative", "energy error", " (relative)"),
        ("constraint_error_final", "final constraint error", ""),
    ):
        v = summary.get(key)
        if isinstance(v, (int, float)):
            facts.append(f"{what} {v:.2g}{unit}")
    return f"{name}: {verdict}" + (f" — {', '.join(facts[:2])}" if facts else "")


def constraint_rows(scenario=None, summary: dict | None = None, m: int = 0):
    """(name, unit) of each constraint row: the scenario's terms, else the summary's rows,
    else "row i" without a unit."""
    cmap = getattr(scenario, "cmap", None)
    if cmap is not None:
        rows = []
        for t in cmap.terms:
            names = [t.name] if t.dim == 1 else [f"{t.name}[{i}]" for i in range(t.dim)]
            rows += [(n, t.unit, t) for n in names]
        if len(rows) == m:
            return _distinct(rows)
    rows = [
        (r.get("row", f"row {i}"), r.get("unit", ""))
        for i, r in enumerate((summary or {}).get("constraint_errors") or [])
    ]
    return rows if len(rows) == m else [(f"row {i}", "") for i in range(m)]


def _distinct(rows):
    """Rows that share a name (three planar angles of one frame) told apart: a planar angle by
    its world axis and frame axis, anything else by its number."""
    seen = [n for n, _, _ in rows]
    out = []
    for i, (n, u, t) in enumerate(rows):
        if seen.count(n) > 1:
            ia, ib = getattr(t, "_ia", None), getattr(t, "_ib", None)
            extra = (
                f"about {'xyz'[ia]}, of {'xyz'[ib]}" if ia is not None and ib is not None else ""
            )
            n = f"{n} ({extra or f'row {i}'})"
        out.append((n, u))
    return out


def joint_columns(scenario=None, n: int = 0):
    """(joint name, torque unit) of each velocity index: N·m for a rotation, N for a slide."""
    robot = getattr(scenario, "robot", None)
    if robot is None or robot.nv != n:
        return [(f"τ{i}", "") for i in range(n)]
    m = robot.model
    out = []
    for i in range(n):
        name = robot.joint_of_v(i)
        kind = m.joints[m.getJointId(name)].shortname() if m.existJointName(name) else ""
        out.append((name, "N" if "Prismatic" in kind else "N·m"))
    return out


def figure_data(
    tr: Trajectory, orbits=(), coords=(), holds=(), scenario=None, summary=None
) -> dict:
    """What the figures of a run draw, as arrays and strings (no matplotlib, nothing of the
    scenario's own): ``head`` (the title), ``portraits`` (per orbit: the closed loop ``tb``,
    ``wb`` in the normalised plane (θ̄, ω̄) [1], the desired ``curves`` (K×2 arrays), the axis
    labels), ``t`` [s] (T,), ``rows`` (axis label, log scale, (name, unit) per curve, T×k
    values) and ``holds`` ((t_start, t_end) [s])."""
    t = tr.t_ticks
    portraits = []
    if orbits and logs.S in tr.logs:
        S = tr.logs[logs.S].reshape(len(t), -1)
        Sd = tr.logs[logs.S_DOT].reshape(len(t), -1)
        for i, orb in enumerate(orbits):
            n = orb.norm
            sign = "−" if n.theta_c >= 0 else "+"  # not "θ − −0.0183" (TALOS's shoulder)
            portraits.append(
                {
                    "tb": n.theta_bar(S[:, i]),
                    "wb": n.omega_bar(Sd[:, i]),
                    "curves": list(orb.curve_bar()),
                    "orbit": orb.name,
                    "coord": coords[i] if i < len(coords) else f"orbit {i}",
                    # plain text with combining marks (θ̄, θ̇), not mathtext: its parser alone
                    # was a fifth of a run's figures
                    "xlabel": f"{THETA_BAR} = {n.alpha_theta:.4g} (θ {sign} {abs(n.theta_c):.4g})",
                    "ylabel": f"{OMEGA_BAR} = {n.alpha_omega:g} {THETA_DOT}",
                }
            )
    rows = []  # (axis label, log scale, curve names, values)

    def values(key):
        return (tr.tau if key == "tau" else tr.logs[key]).reshape(len(t), -1)

    if logs.XI in tr.logs:
        k = values(logs.XI).shape[1]
        names = [(coords[i] if i < len(coords) else f"orbit {i}", "") for i in range(k)]
        rows.append(("orbit error |ξ| [1]", True, names, values(logs.XI)))
    if logs.H_TILDE in tr.logs:
        label, names = r"$|\tilde H| = |H - H_d|$ [J]", [(r"$H - H_d$", "J")]
        rows.append((label, True, names, values(logs.H_TILDE)))
    if logs.X in tr.logs:
        m = values(logs.X).shape[1]
        names = constraint_rows(scenario, summary, m)
        rows.append(("constraint error |xᵢ|", True, names, values(logs.X)))
    n_tau = tr.tau.shape[1] if tr.tau.ndim == 2 else 1
    rows.append(("joint torque τ", False, joint_columns(scenario, n_tau), values("tau")))
    head = title(tr, summary, scenario)
    return {"head": head, "portraits": portraits, "t": t, "rows": rows, "holds": list(holds)}
