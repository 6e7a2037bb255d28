"""``vddo sweep``: a scenario run at many points of its keys, on Dask distributed.

A point assigns values to key paths of the parsed scenario (``simulation.q0[0]``,
``law.K_omega``, ``constraint[1].target``); every point is validated (built, not run) before any
runs. Workers receive the scenario's text and the point and build the robot themselves (nothing
unpicklable is shipped). Rows are appended to ``results.csv`` as they arrive, so a re-run of the
same command skips the points already there (resume); a worker that dies mid-point has its point
rescheduled by Dask, and rows are keyed by point id, so none is lost or duplicated.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import time
import tomllib
from pathlib import Path

import numpy as np

from vddo.exceptions import ConfigError, DivergenceError, VddoError

_SEG = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")
FIELDS = (
    "verdict",
    "converged",
    "orbit_rmse",
    "orbit_distance_rms",
    "constraint_error_final",
    "energy_error_relative",
    "max_effort_ratio",
    "incomputable_ticks",
    "stopped_incomputable_at",
    "state_moved",
    "integration_error_max",
    "sim_seconds",
    "wall_seconds",
    "error",
)


def parse_path(text: str) -> list[str | int]:
    """``constraint[1].target`` → ["constraint", 1, "target"] (ConfigError on bad syntax)."""
    out: list[str | int] = []
    if not isinstance(text, str) or not text:
        raise ConfigError(f"--vary: empty key path {text!r}")
    for seg in text.split("."):
        m = _SEG.match(seg)
        if not m:
            raise ConfigError(
                f"--vary: bad key path {text!r} at {seg!r}: use names and [i], e.g. "
                "simulation.q0[0] or constraint[1].target"
            )
        out.append(m.group(1))
        out += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    return out


def parse_spec(text: str) -> list:
    """``a:b:n`` (n points from a to b inclusive), ``a,b,c``, or a TOML array of any values
    (``[{type = "zda"}, {type = "vddo"}]``, ``["stop", "hold"]``)."""
    if text.lstrip().startswith("["):
        try:
            vals = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"--vary: bad TOML array {text!r}: {e}") from None
        if not vals:
            raise ConfigError(f"--vary: the array {text!r} is empty")
        return vals
    try:
        if ":" in text:
            a, b, n = text.split(":")
            n = int(n)
            if n < 1:
                raise ValueError
            vals = np.linspace(float(a), float(b), n).tolist()
        else:
            vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"--vary: bad values {text!r}: give a:b:n or a,b,c") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"--vary: values {text!r} must be finite numbers")
    return vals


def parse_vary(items: list[str]) -> list[tuple[str, list[float]]]:
    out = []
    for item in items:
        path, eq, spec = item.partition("=")
        if not eq:
            raise ConfigError(f"--vary {item!r}: give PATH=SPEC, e.g. law.K_omega=50:200:4")
        parse_path(path)
        out.append((path, parse_spec(spec)))
    return out


def grid(varies, samples: int | None = None, seed: int = 0) -> list[dict[str, float]]:
    """The points: the full grid of the values, or ``samples`` random points drawn uniformly
    from each key's range [min, max] (from its list, for keys given as a TOML array)."""
    if samples is not None:
        rng = np.random.default_rng(seed)

        def draw(v):
            if all(isinstance(x, float) for x in v):
                return float(rng.uniform(min(v), max(v)))
            return v[int(rng.integers(len(v)))]

        return [{p: draw(v) for p, v in varies} for _ in range(samples)]
    pts = [{}]
    for p, vals in varies:
        pts = [{**q, p: v} for q in pts for v in vals]
    return pts


def apply(raw: dict, path: str, value) -> None:
    """Set ``path`` of a parsed scenario to ``value`` (the key must exist, or be a new leaf of
    an existing table)."""
    keys = parse_path(path)
    node = raw
    for i, k in enumerate(keys):
        last = i == len(keys) - 1
        if isinstance(k, int):
            if not isinstance(node, list) or k >= len(node):
                raise ConfigError(f"--vary {path!r}: no entry [{k}] there")
            if last:
                node[k] = value
            else:
                node = node[k]
        else:
            if not isinstance(node, dict) or (k not in node and not last):
                raise ConfigError(f"--vary {path!r}: no key {k!r} there")
            if last:
                node[k] = value
            else:
                node = node[k]


def _point_raw(text: str, point: dict) -> dict:
    raw = tomllib.loads(text)
    for p, v in point.items():
        apply(raw, p, v)
    return raw


def validate(text: str, file: str, points: list[dict]) -> None:
    """Build every point's scenario (nothing is run); the first that fails is the error."""
    from vddo.scenario.build import build

    for i, pt in enumerate(points):
        try:
            build(_point_raw(text, pt), file)
        except VddoError as e:
            raise ConfigError(f"sweep point {i} {pt}: {' '.join(str(e).split())}") from None


def run_point(text: str, file: str, point: dict, t_final: float | None = None) -> dict:
    """One point: its row (the varied values are added by the caller). Never raises for a
    point's own failure: that is the row's verdict and error."""
    from vddo.scenario.build import build

    t0 = time.perf_counter()
    row = dict.fromkeys(FIELDS)
    try:
        sc = build(_point_raw(text, point), file)
        try:
            tr = sc.run(t_final=t_final)
            s = sc.summarize(tr)
        except DivergenceError as e:
            s = (
                sc.summarize(e.trajectory, e)
                if e.trajectory is not None
                else {"verdict": "diverged"}
            )
        for k in FIELDS:
            if k in s:
                row[k] = s[k]
    except VddoError as e:
        row["verdict"], row["error"] = "error", " ".join(str(e).split())
    row["wall_seconds"] = time.perf_counter() - t0
    return row


def _read_done(csv_path: Path) -> dict[int, dict]:
    if not csv_path.is_file():
        return {}
    with open(csv_path, newline="") as f:
        return {int(r["id"]): r for r in csv.DictReader(f)}


def sweep(
    text: str,
    file: str,
    points: list[dict],
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    t_final: float | None = None,
    progress=None,
) -> list[dict]:
    """Run every point not yet in ``out/results.csv`` on Dask; return all rows by id."""
    from dask.distributed import Client, LocalCluster, as_completed

    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "results.csv"
    keys = list(points[0]) if points else []
    columns = ["id", *keys, *FIELDS]
    done = _read_done(csv_path)
    todo = [i for i in range(len(points)) if i not in done]
    new_file = not csv_path.is_file()
    cluster = None
    if todo:
        if scheduler:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=50,
            )
            client = Client(cluster)
        try:
            futs = {
                client.submit(
                    run_point,
                    text,
                    file,
                    points[i],
                    t_final,
                    key=f"vddo-point-{i}",
                    pure=False,
                    retries=2,
                ): i
                for i in todo
            }
            with open(csv_path, "a", newline="") as f:
                w = csv.DictWriter(f, fieldnames=columns)
                if new_file:
                    w.writeheader()
                for fut in as_completed(futs):
                    i = futs[fut]
                    if i in done:  # never twice
                        continue
                    row = {"id": i, **points[i], **fut.result()}
                    w.writerow({k: _cell(row.get(k)) for k in columns})
                    f.flush()
                    os.fsync(f.fileno())
                    done[i] = row
                    if progress is not None:
                        progress(len(done), len(points))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    rows = [done[i] for i in sorted(done)]
    _parquet(csv_path, out / "results.parquet")
    return rows


def _cell(x):
    if isinstance(x, dict | list):  # a varied table or array: one JSON cell
        return json.dumps(x, sort_keys=True)
    if isinstance(x, float) and not math.isfinite(x):
        return ""
    return "" if x is None else x


def _parquet(csv_path: Path, path: Path) -> None:
    try:
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover - pyarrow is a dependency
        return
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(pacsv.read_csv(csv_path), tmp)
    tmp.replace(path)


def sweep_json(command: list[str], text: str, varies, n: int) -> str:
    from importlib.metadata import version

    import dask
    import pinocchio

    return (
        json.dumps(
            {
                "generator": "vddo",
                "command": command,
                "scenario_text": text,
                "vary": [[p, v] for p, v in varies],
                "points": n,
                "versions": {
                    "vddo": version("vddo"),
                    "pinocchio": pinocchio.__version__,
                    "dask": dask.__version__,
                },
            },
            indent=2,
        )
        + "\n"
    )
