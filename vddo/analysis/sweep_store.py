"""A sweep folder's files: ``sweep.json`` (what the sweep was begun with), ``results.csv`` (one
row per finished point, appended as points finish) and ``results.parquet``.

A resume is allowed only when everything that decides a row is what the sweep began with: the
scenario text, the grid (the varied keys and values, ``--samples``/``--seed``, the points
themselves), the ``--t-final`` override and the vddo version; otherwise the old rows would be
mixed with new ones under the old column names. Each row is one complete line written with a
single append + fsync, so a crash leaves at most one torn last line, which a resume drops (the
file is cut back to its last complete row) and whose point it runs again.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
from pathlib import Path

from vddo.exceptions import OutputError

SWEEP_JSON, RESULTS_CSV, RESULTS_PARQUET = "sweep.json", "results.csv", "results.parquet"


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _vddo_version() -> str:
    return _version("vddo")


def _version(package: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package)
    except PackageNotFoundError:  # pragma: no cover - run from a source tree, not installed
        return "unknown"


def provenance(
    text: str,
    points: list[dict],
    t_final: float | None,
    vary=None,
    samples: int | None = None,
    seed: int | None = None,
) -> dict:
    """What decides a sweep's rows (``vary``: [(path, values)], None where the points are not
    from ``--vary``, as the letter's)."""
    return {
        "scenario_sha256": _sha256(text),
        "vary": None if vary is None else [[p, list(v)] for p, v in vary],
        "samples": samples,
        "seed": seed if samples is not None else None,  # the seed draws nothing on a full grid
        "points": len(points),
        "points_sha256": _sha256(json.dumps(points, sort_keys=True)),
        "t_final": t_final,
        "vddo_version": _vddo_version(),
    }


def sweep_json(
    command: list[str], text: str, prov: dict, columns: list[str], execution: dict | None = None
) -> str:
    """sweep.json: the command, what decides the rows (``prov``), the columns, the scenario's
    text, the versions and how the sweep began to run (``execution``: ``where`` "dask" with
    ``workers`` or ``scheduler``, or "this process" with ``threads``)."""
    import pinocchio

    return (
        json.dumps(
            {
                "generator": "vddo",
                "command": list(command),
                **prov,
                "columns": columns,
                "scenario_text": text,
                "versions": {
                    "vddo": prov["vddo_version"],
                    "pinocchio": pinocchio.__version__,
                    "dask": _version("dask"),  # (not imported for it: 0.3 s)
                },
                **({"execution": execution} if execution is not None else {}),
            },
            indent=2,
        )
        + "\n"
    )


def _short(x, n: int = 120) -> str:
    s = json.dumps(x) if not isinstance(x, str) else x
    return s if len(s) <= n else s[: n - 1] + "…"


def _vary_text(vary) -> str:
    if vary is None:
        return "none"
    return _short(" ".join(f"{p}={_short(v, 60)}" for p, v in vary), 200)


def differences(old: dict, new: dict) -> list[str]:
    """What changed between the provenance a sweep began with and this one (empty: none)."""
    out = []
    if old.get("scenario_sha256") != new["scenario_sha256"]:
        out.append("the scenario text changed since this sweep began")
    if old.get("vary") != new["vary"]:
        out.append(
            f"--vary differs: it began with {_vary_text(old.get('vary'))}, now "
            f"{_vary_text(new['vary'])}"
        )
    elif (old.get("samples"), old.get("seed")) != (new["samples"], new["seed"]):
        out.append(
            f"--samples/--seed differ: it began with --samples {old.get('samples')} --seed "
            f"{old.get('seed')}, now --samples {new['samples']} --seed {new['seed']}"
        )
    elif old.get("points_sha256") != new["points_sha256"]:
        out.append(f"its points differ ({old.get('points')} then, {new['points']} now)")
    if old.get("t_final") != new["t_final"]:
        out.append(f"--t-final differs: it began with {old.get('t_final')}, now {new['t_final']}")
    if old.get("vddo_version") != new["vddo_version"]:
        out.append(
            f"the vddo version differs: it began with {old.get('vddo_version')}, now "
            f"{new['vddo_version']}"
        )
    return out


def check_resume(out: Path, prov: dict, columns: list[str], flag: str = "--out") -> bool:
    """True if ``out`` holds a sweep this one resumes, False if it is to be a new one; an
    :class:`OutputError` naming what differs if it holds a sweep of other inputs. ``out`` has
    passed :func:`vddo.outputs.check_run_dir` with ``kind="sweep"``."""
    from vddo.outputs import is_vddo_dir

    if not is_vddo_dir(out, "sweep"):
        return False
    fresh = f"give another {flag} to start a fresh sweep"
    try:
        old = json.loads((out / SWEEP_JSON).read_text())
        if not isinstance(old, dict):
            raise ValueError
    except (OSError, ValueError, UnicodeDecodeError):
        raise OutputError(
            f"{flag} {str(out)!r} holds no readable {SWEEP_JSON}, so what its rows were run with "
            f"is unknown; it is left untouched: {fresh}",
            path=str(out),
        ) from None
    diff = differences(old, prov)
    if diff:
        raise OutputError(
            f"{flag} {str(out)!r}: {'; '.join(diff)}; its rows are left untouched: resume with "
            f"what it began with, or {fresh}",
            path=str(out),
        )
    read_rows(out / RESULTS_CSV, columns, prov["points"], flag)  # refuse a foreign header now
    return True


def _line(columns: list[str], row: dict) -> bytes:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([_cell(row.get(k)) for k in columns])
    return buf.getvalue().encode()


def _cell(x):
    if isinstance(x, dict | list):  # a varied table or array: one JSON cell
        return json.dumps(x, sort_keys=True)
    if isinstance(x, str) and ("\n" in x or "\r" in x):  # a row is one line: see read_rows
        return json.dumps(x)
    if isinstance(x, float) and not math.isfinite(x):
        return ""
    return "" if x is None else x


def header(columns: list[str]) -> bytes:
    return _line(columns, dict(zip(columns, columns, strict=True)))


def read_rows(
    path: Path, columns: list[str], n: int, flag: str = "--out"
) -> tuple[dict[int, dict], int | None]:
    """The rows of ``results.csv`` by id and, where its last line is torn (no newline at its end
    or the wrong number of fields: a crash mid-write), the length to cut the file back to
    (None: nothing to cut). A missing file has no rows. An :class:`OutputError` for a header
    other than ``columns`` or a damaged row before the last."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return {}, None
    bad = f"give another {flag} to start a fresh sweep"
    lines = data.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()
    ends = []  # the length of the file through each line's newline (or to its end, if none)
    pos = 0
    for ln in lines:
        pos += len(ln) + 1
        ends.append(min(pos, len(data)))
    torn_header = len(lines) == 1 and not data.endswith(b"\n")
    if not lines or (torn_header and header(columns).startswith(data)):
        return {}, 0 if data else None  # no complete header: write it again
    try:
        head = next(csv.reader([lines[0].decode()]))
    except (UnicodeDecodeError, csv.Error):
        head = None
    if head != columns:
        raise OutputError(
            f"{flag} {str(path)!r} has the columns {_short(','.join(head or ['?']))}, not this "
            f"sweep's {_short(','.join(columns))}; it is left untouched: {bad}",
            path=str(path),
        )
    rows: dict[int, dict] = {}
    for k, ln in enumerate(lines[1:], start=1):
        last = k == len(lines) - 1
        try:
            fields = next(csv.reader([ln.decode()]))
        except (UnicodeDecodeError, csv.Error, StopIteration):
            fields = None
        if last and (not data.endswith(b"\n") or fields is None or len(fields) != len(columns)):
            return rows, ends[k - 1]
        why = None
        if fields is None or len(fields) != len(columns):
            why = f"has {len(fields) if fields else 0} fields, not {len(columns)}"
        elif not fields[0].isdigit() or int(fields[0]) >= n:
            why = f"has the id {fields[0]!r}, not one of 0 … {n - 1}"
        elif int(fields[0]) in rows:
            why = f"repeats the id {fields[0]}"
        if why:
            raise OutputError(
                f"{flag} {str(path)!r}: line {k + 1} {why}; the file was changed outside vddo "
                f"and is left untouched: {bad}",
                path=str(path),
            )
        rows[int(fields[0])] = dict(zip(columns, fields, strict=True))
    return rows, None


class Rows:
    """``results.csv`` opened for appending: :meth:`append` writes one complete row with a single
    write and an fsync (the manifest's entry is refreshed at most every ``every`` seconds and by
    :meth:`close`, so rows appended since are still accepted on a resume: the entry checks only
    the bytes it recorded)."""

    def __init__(self, folder: Path, columns: list[str], cut: int | None, every: float = 1.0):
        from vddo.outputs import record

        self.folder, self.columns, self.every = folder, columns, every
        path = folder / RESULTS_CSV
        self.fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            if cut is not None:
                os.ftruncate(self.fd, cut)
            if os.fstat(self.fd).st_size == 0:
                self._write(header(columns))
            record(folder, path, append=True)
        except BaseException:
            os.close(self.fd)
            raise
        self._record = record
        self._last = _now()

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:  # a regular file takes it in one call; the loop guards a short write only
            view = view[os.write(self.fd, view) :]
        os.fsync(self.fd)

    def append(self, row: dict) -> None:
        self.extend([row])

    def extend(self, rows: list[dict]) -> None:
        """Append ``rows`` in one write and one fsync (complete lines: a crash tears the last
        at most, as for one row)."""
        if not rows:
            return
        self._write(b"".join(_line(self.columns, r) for r in rows))
        if _now() - self._last >= self.every:
            self._record(self.folder, self.folder / RESULTS_CSV, append=True)
            self._last = _now()

    def close(self) -> None:
        try:
            self._record(self.folder, self.folder / RESULTS_CSV, append=True)
        finally:
            os.close(self.fd)


def _now() -> float:
    import time

    return time.monotonic()


def write_parquet(folder: Path) -> Path | None:
    """``results.parquet`` from ``results.csv`` (through a temporary file renamed in place)."""
    try:
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover - pyarrow is a dependency
        return None
    path = folder / RESULTS_PARQUET
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        pq.write_table(pacsv.read_csv(folder / RESULTS_CSV), tmp)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
