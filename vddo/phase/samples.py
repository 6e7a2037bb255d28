"""Samples of a periodic motion in its phase plane (θ, ω), read from a file for an orbit fit.

A file holds either the phase plane itself, arrays ``theta`` [rad or m] and ``omega``
[rad/s or m/s], or the motion in time, ``t`` [s] and ``q`` (or a column named by the caller)
of the phase coordinate, differentiated here: ω = dq/dt by second-order differences
(:func:`numpy.gradient`, exact for quadratics on uneven times). Two formats: a CSV with a header
row naming the columns (``#`` starts a comment line) or a NumPy ``.npz`` with the same arrays;
a trajectory.npz of ``vddo run`` with one phase coordinate gives its logged θ = s, ω = ṡ over
its last converged periods (:func:`last_periods`). Every failure is one
:class:`~vddo.exceptions.ConfigError` line naming the file.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import zipfile
from pathlib import Path

import numpy as np

from vddo.exceptions import ConfigError

MAX_BYTES = 64 * 2**20
"""Files larger than this are refused (a recording of a motion is far smaller)."""
MAX_SAMPLES = 20000
"""More samples are thinned evenly to this many (the fit needs a few hundred)."""
PERIODS = 3


def read_samples(
    path: str | Path, column: str | None = None, periods: int = PERIODS
) -> tuple[np.ndarray, np.ndarray, str]:
    """(θ, ω, what was read) from the CSV or npz at ``path``; ``column`` names the q column of a
    time series (default ``q``), ``periods`` how many last periods of a vddo run are taken."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if not p.is_file():
            raise ConfigError(f"data file {str(path)!r} is not a file")
        if size > MAX_BYTES:
            raise ConfigError(f"data file {str(path)!r} is {size / 2**20:.0f} MiB (at most 64)")
        if p.suffix.lower() == ".npz":
            arrays = _read_npz(p, periods)
        else:
            arrays = _read_csv(p.read_text(encoding="utf-8-sig"))
        theta, omega, what = _phase(arrays, column)
    except ConfigError as e:
        msg = str(e)
        raise ConfigError(msg if str(path) in msg else f"data file {str(path)!r}: {msg}") from None
    except (OSError, UnicodeDecodeError) as e:
        why = getattr(e, "strerror", None) or str(e)
        raise ConfigError(f"data file {str(path)!r} cannot be read: {why}") from None
    if theta.size > MAX_SAMPLES:  # evenly thinned: a long recording at a fine step
        keep = np.linspace(0, theta.size - 1, MAX_SAMPLES).round().astype(int)
        theta, omega = theta[keep], omega[keep]
        what += f", thinned to {MAX_SAMPLES} samples"
    return theta, omega, what


def _read_csv(text: str) -> dict[str, np.ndarray]:
    rows = [r for r in csv.reader(io.StringIO(text)) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise ConfigError("holds no rows (a CSV needs a header row: theta,omega or t,q)")
    names = [h.strip() for h in rows[0]]
    if len(set(names)) != len(names) or not all(names):
        raise ConfigError(f"its header row {','.join(names)!r} has an empty or repeated name")
    cols: list[list[float]] = [[] for _ in names]
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(names):
            raise ConfigError(f"row {i} has {len(r)} fields; the header names {len(names)}")
        for j, x in enumerate(r):
            try:
                cols[j].append(float(x))
            except ValueError:
                raise ConfigError(
                    f"row {i}, column {names[j]!r}: {x.strip()!r} is no number"
                ) from None
    return {n: np.array(c) for n, c in zip(names, cols, strict=True)}


def _read_npz(p: Path, periods: int) -> dict[str, np.ndarray]:
    try:
        with np.load(p, allow_pickle=False) as f:
            arrays = {k: np.asarray(f[k]) for k in f.files}
    except (ValueError, zipfile.BadZipFile, EOFError, KeyError) as e:
        raise ConfigError(f"is not a readable .npz ({' '.join(str(e).split())})") from None
    if "meta" in arrays and "log__s" in arrays:  # a trajectory.npz of vddo run
        s, w = arrays["log__s"], arrays.get("log__s_dot")
        if w is None or s.shape != w.shape or s.ndim != 1:
            k = s.shape[1] if s.ndim == 2 else "?"
            raise ConfigError(
                f"is a vddo run with {k} phase coordinates; fit one with `vddo orbit fit RUN.npz "
                "--coordinate JOINT --out orbit.toml`"
            )
        t = arrays["t"][: len(s)]
        sel, how = last_periods(t, s, w, periods)
        try:
            meta = json.loads(str(arrays["meta"]))
        except ValueError:
            meta = {}
        name = meta.get("scenario", "a vddo run") if isinstance(meta, dict) else "a vddo run"
        return {"theta": s[sel], "omega": w[sel], "_what": np.array(f"{name}: θ = s, {how}")}
    return arrays


def _phase(a: dict[str, np.ndarray], column: str | None) -> tuple[np.ndarray, np.ndarray, str]:
    found = ", ".join(k for k in a if not k.startswith("_")) or "none"
    what = str(a.pop("_what", ""))
    if column is None and "theta" in a and "omega" in a:
        theta, omega = _vector(a, "theta"), _vector(a, "omega")
        if theta.size != omega.size:
            raise ConfigError(f"theta has {theta.size} samples and omega {omega.size}")
        return theta, omega, what or f"{theta.size} samples of theta, omega"
    q = column or "q"
    if "t" not in a or q not in a:
        raise ConfigError(
            f"needs columns theta, omega or t, {q} (found: {found})"
            if column is None
            else f"needs columns t and {column} (found: {found})"
        )
    t, x = _vector(a, "t"), _vector(a, q)
    if t.size != x.size:
        raise ConfigError(f"t has {t.size} samples and {q} {x.size}")
    if t.size < 3 or not np.all(np.diff(t) > 0):
        raise ConfigError("t must increase strictly over at least 3 samples")
    return x, np.gradient(x, t, edge_order=2), f"{t.size} samples of t, {q} (ω = d{q}/dt)"


def _vector(a: dict[str, np.ndarray], key: str) -> np.ndarray:
    v = a[key]
    if v.ndim != 1 or v.dtype.kind not in "fiu" or not np.isfinite(v).all():
        raise ConfigError(f"{key} must be a 1-D array of finite numbers, got {v.dtype} {v.shape}")
    return v.astype(float)


def last_periods(
    t: np.ndarray, theta: np.ndarray, omega: np.ndarray, periods: int = PERIODS
) -> tuple[slice, str]:
    """The samples of the last ``periods`` whole periods of a run (fewer if it holds fewer),
    periods cut where ω turns from > 0 to ≤ 0 (θ at a maximum), and what was taken: the count,
    the mean period [s] and the spread of θ's range between those periods (the run's
    convergence: a spread of a few 1e-4 is a steady cycle)."""
    theta, omega = np.asarray(theta, float), np.asarray(omega, float)
    if not (np.isfinite(theta).all() and np.isfinite(omega).all()):
        raise ConfigError("the run holds non-finite values (it diverged)")
    cut = np.nonzero((omega[:-1] > 0) & (omega[1:] <= 0))[0] + 1
    if len(cut) < 2:
        raise ConfigError(
            f"the run holds {max(len(cut) - 1, 0)} whole periods of its phase coordinate (ω "
            "turns from > 0 to ≤ 0 fewer than twice); a longer run is needed"
        )
    k = min(periods, len(cut) - 1)
    edges = cut[-1 - k :]
    ranges = [np.ptp(theta[a:b]) for a, b in itertools.pairwise(edges)]
    spread = (max(ranges) - min(ranges)) / max(max(ranges), 1e-300)
    T = float(np.mean(np.diff(t[edges])))
    how = f"the last {k} period(s), T = {T:.4g} s, range spread {spread:.1e}"
    return slice(int(edges[0]), int(edges[-1])), how
