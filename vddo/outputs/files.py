"""Single output files (``--summary``, ``--json``) and strict JSON: written through a temporary
file renamed in place, replacing only a file vddo wrote (a JSON object with
``"generator": "vddo"``) or nothing."""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from vddo.exceptions import OutputError

GENERATOR = "vddo"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _mode(base: int) -> int:
    return base & ~_umask()


def _write_error(out, e: OSError) -> OutputError:
    why = e.strerror or str(e)
    where = f" ({e.filename})" if getattr(e, "filename", None) else ""
    return OutputError(
        f"writing {str(out)!r} failed: {why}{where}; nothing was left behind", path=str(out)
    )


def check_output_file(path: str | Path, flag: str) -> Path:
    """``path`` if vddo may write it: its folder exists and is writable, and it is absent or a
    JSON file vddo wrote. Raise :class:`OutputError` otherwise."""
    p = Path(os.path.abspath(path))
    if not p.parent.is_dir():
        raise OutputError(
            f"{flag} {str(path)!r}: folder {str(p.parent)!r} does not exist", str(path)
        )
    if not os.access(p.parent, os.W_OK | os.X_OK):
        raise OutputError(
            f"{flag} {str(path)!r}: folder {str(p.parent)!r} is not writable", str(path)
        )
    if p.exists() or p.is_symlink():
        if not _is_vddo_json(p):
            raise OutputError(
                f"{flag} {str(path)!r} exists and was not written by vddo; it is left untouched: "
                f"give another {flag}",
                path=str(path),
            )
    return p


def _is_vddo_json(p: Path) -> bool:
    if not p.is_file() or p.is_symlink():
        return False
    try:
        data = json.loads(p.read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    return isinstance(data, dict) and data.get("generator") == GENERATOR


def strict(obj):
    """``obj`` with every non-finite float replaced by None (for strict JSON)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): strict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict(v) for v in obj]
    if hasattr(obj, "tolist"):  # numpy scalars and arrays
        return strict(obj.tolist())
    return obj


def dumps(obj) -> str:
    """Strict JSON (NaN/Infinity become null; ``allow_nan=False`` proves none is left)."""
    return json.dumps(strict(obj), indent=2, allow_nan=False) + "\n"


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file beside it renamed in place."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, _mode(0o666))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary file beside ``path`` for a writer that needs a file name (ffmpeg): renamed
    onto ``path`` (umask modes) when the block ends, removed if it raises."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, _mode(0o666))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class StagedFile:
    """A file written beside its target under a temporary name: :meth:`commit` renames it in
    place, :meth:`discard` removes it."""

    def __init__(self, tmp: Path, target: Path):
        self.tmp, self.target = tmp, target

    def commit(self) -> Path:
        check_output_file(self.target, "--summary")  # may have changed meanwhile
        os.replace(self.tmp, self.target)
        return self.target

    def discard(self) -> None:
        Path(self.tmp).unlink(missing_ok=True)


def stage_json(path: str | Path, obj: dict, flag: str) -> StagedFile:
    """Strict JSON of ``obj`` staged beside ``path`` (checked as :func:`check_output_file`);
    a full disk raises :class:`OutputError` naming ``path`` and leaves nothing."""
    p = check_output_file(path, flag)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(dumps({"generator": GENERATOR, **obj}))
        os.chmod(tmp, _mode(0o666))
    except BaseException as e:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(e, OSError):
            raise _write_error(path, e) from None
        raise
    return StagedFile(Path(tmp), p)


def write_json(path: str | Path, obj: dict, flag: str) -> Path:
    """Strict JSON of ``obj`` (tagged ``"generator": "vddo"``) to ``path``, atomically, replacing
    only a file vddo wrote."""
    p = check_output_file(path, flag)
    return write_text_atomic(p, dumps({"generator": GENERATOR, **obj}))
