"""``vddo orbit fit``: a recorded periodic motion as a scenario's ``[orbit]`` table.

The samples (a CSV or .npz of θ, ω or t, q — :mod:`vddo.phase.samples` — or a vddo run's
trajectory.npz, over its last periods) are fitted by :func:`vddo.phase.fourier.fit_fourier` and
written as ``[orbit] type = "fourier"`` with its coefficients and normalisation inline (repr
floats, so the table loads back to the same orbit bit for bit), the fit's report in comments.
The output file is never replaced: an existing ``--out`` is refused before any work.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from vddo.cli.common import EXIT_OK
from vddo.exceptions import ConfigError


def add_orbit_parser(sub) -> None:
    """Register ``vddo orbit fit`` on the subparsers of ``vddo``."""
    o = sub.add_parser("orbit", help="orbits from data: fit a recorded motion")
    osub = o.add_subparsers(dest="orbit_cmd", required=True)
    f = osub.add_parser(
        "fit",
        help="fit a closed orbit to samples and write it as a scenario [orbit] table",
        description="Fit ξ̄ = ρ̄² g(φ) − 1 (g a Fourier series, the order cross-validated) to a "
        "periodic motion and write it as [orbit] type = 'fourier' (README: Orbits from a "
        "demonstration).",
    )
    f.add_argument(
        "data",
        help="a CSV or .npz with theta, omega (or t, q) columns, or a vddo run's trajectory.npz",
    )
    f.add_argument(
        "--coordinate",
        metavar="NAME",
        help="a run's npz: the 1-DOF joint whose q, v are fitted (default: the run's phase "
        "coordinate); a CSV/npz: the column holding q beside t",
    )
    f.add_argument(
        "--order", default="auto", help="harmonics N of g, or 'auto' (cross-validated, default)"
    )
    f.add_argument(
        "--periods", default="3", help="a run's npz: the last whole periods fitted (default 3)"
    )
    f.add_argument("--out", help="the TOML file to write (must not exist; default: stdout)")
    f.set_defaults(fn=cmd_orbit_fit)


def _count(text: str, flag: str, low: int, high: int, auto: bool = False) -> int | None:
    if auto and text == "auto":
        return None
    try:
        n = int(text)
    except ValueError:
        n = low - 1
    if not low <= n <= high:
        what = "'auto' or " if auto else ""
        raise ConfigError(f"{flag} {text!r}: give {what}an integer in [{low}, {high}]")
    return n


def _check_out(out: str) -> Path:
    p = Path(os.path.abspath(out))
    if p.exists() or p.is_symlink():
        raise ConfigError(f"--out {out!r} exists; it is left untouched: give another --out")
    if not p.parent.is_dir():
        raise ConfigError(f"--out {out!r}: folder {str(p.parent)!r} does not exist")
    if not os.access(p.parent, os.W_OK | os.X_OK):
        raise ConfigError(f"--out {out!r}: folder {str(p.parent)!r} is not writable")
    return p


def cmd_orbit_fit(a) -> int:
    from vddo.phase.fourier import MAX_ORDER, fit_fourier

    order = _count(a.order, "--order", 0, MAX_ORDER, auto=True)
    periods = _count(a.periods, "--periods", 1, 1000)
    out = _check_out(a.out) if a.out else None
    theta, omega, what = _samples(a.data, a.coordinate, periods or 3)
    try:
        orbit = fit_fourier(theta, omega, order)
    except ConfigError as e:
        raise ConfigError(f"{a.data}: {e}") from None
    text = orbit_toml(orbit, f"{a.data} ({what})")
    if out is None:
        sys.stdout.write(text)
        print(f"vddo: {orbit.fit.describe()}", file=sys.stderr)  # type: ignore[union-attr]
        return EXIT_OK
    try:
        with open(out, "x", encoding="utf-8") as fh:  # "x": never replaces a file
            fh.write(text)
    except FileExistsError:
        raise ConfigError(f"--out {a.out!r} appeared meanwhile; it is left untouched") from None
    except BaseException:
        out.unlink(missing_ok=True)
        raise
    print(f"vddo: fitted {what}: {orbit.fit.describe()}")  # type: ignore[union-attr]
    print(out)
    return EXIT_OK


def _samples(data: str, coordinate: str | None, periods: int) -> tuple[np.ndarray, ...]:
    """(θ, ω, what) of DATA: a run's q, v of ``coordinate`` over its last periods, or a file's
    samples (:func:`vddo.phase.samples.read_samples`)."""
    from vddo.phase.samples import last_periods, read_samples

    if not (Path(data).suffix.lower() == ".npz" and _is_run(data)):
        return read_samples(data, coordinate)
    if coordinate is None:
        th, om, what = read_samples(data, None, periods)  # the logged phase coordinate
        return th, om, what
    from vddo import scenario
    from vddo.sim.trajectory import Trajectory

    tr = Trajectory.load(data)
    text = tr.meta.get("scenario_text")
    if not (isinstance(text, str) and text):
        raise ConfigError(f"{data!r} carries no scenario (meta has no scenario_text)")
    sc = scenario.loads(text, str(tr.meta.get("file", "<scenario>")), tr.meta.get("overrides"))
    robot = sc.robot
    tr.check_against(robot.model.nq, robot.model.nv, data)
    if coordinate not in robot.joint_names:
        raise ConfigError(
            f"--coordinate {coordinate!r}: no such joint; joints: {', '.join(robot.joint_names)}"
        )
    jid = robot.joint_id(coordinate)
    if robot.model.nvs[jid] != 1:
        raise ConfigError(f"--coordinate {coordinate!r}: a phase coordinate is a 1-DOF joint")
    iq, iv = robot.joint_q_index(coordinate), robot.model.idx_vs[jid]
    q = tr.q[:, iq]
    if robot.model.nqs[jid] == 2:  # continuous: (cos, sin) → the unwrapped angle
        q = np.unwrap(np.arctan2(tr.q[:, iq + 1], tr.q[:, iq]))
    v = tr.v[:, iv]
    sel, how = last_periods(tr.t, q, v, periods)
    return q[sel], v[sel], f"{sc.name}: {coordinate} q, v, {how}"


def _is_run(path: str) -> bool:
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
    except (OSError, zipfile.BadZipFile):
        return False
    return {"meta.npy", "q.npy", "v.npy", "t.npy"} <= names


def _numbers(xs, per_line: int = 3) -> str:
    items = [repr(float(x)) for x in xs]
    if len(items) <= per_line:
        return "[" + ", ".join(items) + "]"
    rows = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return "[\n    " + ",\n    ".join(rows) + ",\n]"


def orbit_toml(orbit, source: str) -> str:
    """The ``[orbit]`` table of a :class:`~vddo.phase.fourier.FourierOrbit` (TOML text)."""
    n, fit = orbit.norm, orbit.fit
    lines = [
        f"# fitted by vddo orbit fit to {' '.join(source.split())}",
        *([f"# {fit.describe()}"] if fit is not None else []),
        "# ξ̄ = ρ̄² g(φ) − 1, g(φ) = cosine[0] + Σ cosine[k] cos kφ + sine[k−1] sin kφ",
        "[orbit]",
        'type = "fourier"',
        f"alpha_theta = {float(n.alpha_theta)!r}",
        f"alpha_omega = {float(n.alpha_omega)!r}",
        f"theta_c = {float(n.theta_c)!r}",
        f"omega_c = {float(n.omega_c)!r}",
        f"cosine = {_numbers(orbit.cosine)}",
        f"sine = {_numbers(orbit.sine)}",
    ]
    return "\n".join(lines) + "\n"
