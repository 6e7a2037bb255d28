"""Output folders and files that never touch what the user made.

A run folder is vddo's when it holds the marker file :data:`MARKER`. vddo writes a run folder by
filling a staging folder beside the target and renaming it in place; it replaces an existing
target only when that target is its own (marked) or an empty folder, and refuses anything else
before any work is done. Single output files (``--summary``, ``--json``) are written through a
temporary file renamed in place and replace only a file vddo wrote (a JSON object with
``"generator": "vddo"``) or nothing.

Everything here runs *before* the simulation (:func:`check_run_dir`, :func:`check_output_file`)
and again at write time, since the file system may change during a run.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
from pathlib import Path

from vddo.exceptions import OutputError

MARKER = ".vddo-run"
GENERATOR = "vddo"
_NAME = re.compile(r"^[A-Za-z0-9_.\-]+$")


def check_name(name: str) -> str | None:
    """Why ``name`` cannot be a run folder's name under ``results/`` (None if it can): letters,
    digits, ``_ - .``, not ``.`` or ``..``, at most 100 characters."""
    if not isinstance(name, str) or not name:
        return "must be a non-empty string"
    if name in (".", "..") or not _NAME.match(name) or len(name) > 100:
        return "may hold only letters, digits, '_', '-' and '.' (not '.' or '..', ≤ 100 characters)"
    return None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _mode(base: int) -> int:
    return base & ~_umask()


def is_vddo_dir(path: Path) -> bool:
    return (path / MARKER).is_file()


def check_run_dir(out: str | Path, flag: str = "--out") -> Path:
    """The absolute run folder ``out`` if vddo may (re)place it: it does not exist, or it is an
    empty folder, or it is a folder vddo made. Raise :class:`OutputError` otherwise; nothing is
    created."""
    p = Path(out)
    a = Path(os.path.abspath(p))
    cwd = Path(os.getcwd())
    if a == cwd or a in cwd.parents:
        raise OutputError(
            f"{flag} {str(out)!r} is the working folder or one above it; vddo writes a run into a "
            "folder of its own: give a new folder, e.g. --out results/my_run",
            path=str(out),
        )
    if a.exists() or a.is_symlink():
        if not a.is_dir() or a.is_symlink():
            raise OutputError(
                f"{flag} {str(out)!r} exists and is not a folder; give another {flag}", str(out)
            )
        if not is_vddo_dir(a) and any(a.iterdir()):
            raise OutputError(
                f"{flag} {str(out)!r} holds files vddo did not write; it is left untouched: "
                f"give another {flag} (a new or empty folder, or an earlier vddo run)",
                path=str(out),
            )
    parent = _existing_ancestor(a.parent)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{flag} {str(out)!r}: folder {str(parent)!r} is not writable", str(out))
    return a


def _existing_ancestor(p: Path) -> Path:
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    if not p.is_dir():
        raise OutputError(f"{str(p)!r} is a file, not a folder", path=str(p))
    return p


class RunDir:
    """A staging folder for the run folder ``out``; :meth:`commit` renames it into place.

    Use as a context manager: an exception inside removes the staging folder (only it)."""

    def __init__(self, out: str | Path, flag: str = "--out"):
        self.out = check_run_dir(out, flag)
        self.flag = flag
        parent = self.out.parent
        _makedirs(parent)
        self.tmp = Path(
            tempfile.mkdtemp(prefix=f".{self.out.name}.", suffix=".staging", dir=parent)
        )
        os.chmod(self.tmp, _mode(0o777))
        (self.tmp / MARKER).write_text("a run folder written by vddo; vddo may replace it\n")

    def __enter__(self) -> RunDir:
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
        return False

    def commit(self) -> Path:
        """Move the staging folder to ``out``, replacing only a vddo or empty folder there."""
        check_run_dir(self.out, self.flag)  # the file system may have changed during the run
        old = None
        if self.out.exists():
            if is_vddo_dir(self.out):
                old = self.out.with_name(f".{self.out.name}.{os.getpid()}.old")
                self.out.rename(old)
            else:
                self.out.rmdir()  # empty (checked above); fails rather than deletes otherwise
        self.tmp.rename(self.out)
        if old is not None and is_vddo_dir(old):
            shutil.rmtree(old)
        return self.out


def _makedirs(p: Path) -> bool:
    if p.is_dir():
        return False
    os.makedirs(p, mode=0o777, exist_ok=True)  # the mode is masked by the umask
    return True


def check_files_dir(path: str | Path, flag: str) -> Path:
    """The absolute folder ``path`` if vddo may write files into it: absent, empty, or marked
    as vddo's (files of the same names are replaced, nothing else is touched)."""
    a = Path(os.path.abspath(path))
    if a.exists() or a.is_symlink():
        if not a.is_dir():
            raise OutputError(f"{flag} {str(path)!r} exists and is not a folder", str(path))
        if not is_vddo_dir(a) and any(a.iterdir()):
            raise OutputError(
                f"{flag} {str(path)!r} holds files vddo did not write; it is left untouched: "
                f"give another {flag} (a new or empty folder, or one vddo wrote)",
                path=str(path),
            )
        if not os.access(a, os.W_OK | os.X_OK):
            raise OutputError(f"{flag} {str(path)!r} is not writable", str(path))
    else:
        parent = _existing_ancestor(a.parent)
        if not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(f"{flag} {str(path)!r}: {str(parent)!r} is not writable", str(path))
    return a


def prepare_files_dir(path: str | Path, flag: str) -> Path:
    """:func:`check_files_dir`, then create the folder (umask modes) and mark it as vddo's."""
    a = check_files_dir(path, flag)
    _makedirs(a)
    if not is_vddo_dir(a):
        write_text_atomic(a / MARKER, "a folder of files written by vddo\n")
    return a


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


def write_json(path: str | Path, obj: dict, flag: str) -> Path:
    """Strict JSON of ``obj`` (tagged ``"generator": "vddo"``) to ``path``, atomically, replacing
    only a file vddo wrote."""
    p = check_output_file(path, flag)
    return write_text_atomic(p, dumps({"generator": GENERATOR, **obj}))
