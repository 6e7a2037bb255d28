"""Output folders and files that never touch what the user made.

A folder is vddo's when it holds the marker file :data:`MARKER` with a manifest: the kind of
folder (``run``, ``files``, ``sweep``) and every file vddo wrote into it, with its size and
SHA-256. vddo writes a run folder by filling a staging folder beside the target and renaming it
in place; it replaces or adds to an existing folder only when that folder is empty, or holds
exactly what its manifest lists, unchanged; anything else (a user's file added beside the
outputs, an output edited since) is refused before any work, with the list of those files.

Everything here runs *before* the simulation (:func:`check_run_dir`, :func:`check_output_file`)
and again at write time, since the file system may change during a run.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import secrets
import shutil
from pathlib import Path

from vddo.exceptions import OutputError
from vddo.outputs.files import GENERATOR, _mode, _write_error, write_text_atomic

MARKER = ".vddo-run"
_NAME = re.compile(r"^[A-Za-z0-9_.\-]+$")
_CHUNK = 1 << 20


def check_name(name: str) -> str | None:
    """Why ``name`` cannot be a run folder's name under ``results/`` (None if it can): letters,
    digits, ``_ - .``, not ``.`` or ``..``, at most 100 characters."""
    if not isinstance(name, str) or not name:
        return "must be a non-empty string"
    if name in (".", "..") or not _NAME.match(name) or len(name) > 100:
        return "may hold only letters, digits, '_', '-' and '.' (not '.' or '..', ≤ 100 characters)"
    return None


# --- the manifest -------------------------------------------------------------------------------
# The marker is a JSON object {"generator": "vddo", "kind": ..., "files": {relpath: entry}}, one
# entry per file vddo wrote: {"size": bytes, "sha256": hex}; an entry with "append": true is a
# file vddo appends to (a sweep's rows): it is unchanged while its first `size` bytes are.


def _digest(path: Path, limit: int | None = None) -> str:
    h = hashlib.sha256()
    left = limit
    with open(path, "rb") as f:
        while left is None or left > 0:
            chunk = f.read(_CHUNK if left is None else min(_CHUNK, left))
            if not chunk:
                break
            h.update(chunk)
            if left is not None:
                left -= len(chunk)
    return h.hexdigest()


def _entry(path: Path, append: bool = False) -> dict:
    e = {"size": path.stat().st_size, "sha256": _digest(path)}
    if append:
        e["append"] = True
    return e


def read_manifest(folder: Path) -> dict | None:
    """The manifest of a vddo folder, or None where ``folder`` holds no readable one (a marker
    from a vddo before manifests, or a damaged one, counts as none)."""
    try:
        data = json.loads((Path(folder) / MARKER).read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not (isinstance(data, dict) and data.get("generator") == GENERATOR):
        return None
    files = data.get("files")
    if not isinstance(files, dict) or not all(isinstance(v, dict) for v in files.values()):
        return None
    return data


def _write_manifest(folder: Path, kind: str, files: dict) -> None:
    text = json.dumps({"generator": GENERATOR, "kind": kind, "files": files}, indent=1)
    write_text_atomic(Path(folder) / MARKER, text + "\n")


def _matches(path: Path, e: dict) -> bool:
    try:
        if not path.is_file() or path.is_symlink():
            return False
        size = path.stat().st_size
        if e.get("append"):
            return size >= e["size"] and _digest(path, e["size"]) == e["sha256"]
        return size == e["size"] and _digest(path) == e["sha256"]
    except (OSError, KeyError, TypeError):
        return False


def foreign_files(folder: Path) -> list[str]:
    """What in ``folder`` vddo did not write, or changed since it wrote it (relative paths,
    sorted; a changed file is marked "(changed)"). An empty folder has none; a folder without
    a manifest has all its entries."""
    folder = Path(folder)
    man = read_manifest(folder)
    files = man["files"] if man else {}
    out = []
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder).as_posix()
        if rel == MARKER or (p.is_dir() and not p.is_symlink()):
            continue
        e = files.get(rel)
        if e is None:
            out.append(rel)
        elif not _matches(p, e):
            out.append(f"{rel} (changed)")
    if (folder / MARKER).exists() and man is None:
        out.insert(0, f"{MARKER} (no manifest: written by an older vddo or damaged)")
    # empty sub-folders are vddo's only if it listed files under them
    return out


def _foreign_message(flag: str, out, found: list[str]) -> str:
    shown = ", ".join(found[:8]) + (f", ... ({len(found) - 8} more)" if len(found) > 8 else "")
    return (
        f"{flag} {str(out)!r} holds files vddo did not write or that changed since: {shown}; "
        f"nothing was touched: give another {flag}, or move those files away"
    )


def is_vddo_dir(path: Path, kind: str | None = None) -> bool:
    """``path`` holds a vddo manifest (of ``kind``, where given)."""
    man = read_manifest(Path(path))
    return man is not None and (kind is None or man.get("kind") == kind)


def record(folder: str | Path, paths, append: bool = False) -> None:
    """Add (or refresh) the manifest entries of files vddo has just written into ``folder``
    (a folder vddo made: :class:`RunDir`, :func:`prepare_files_dir`)."""
    folder = Path(folder)
    man = read_manifest(folder) or {"kind": "files", "files": {}}
    files = dict(man["files"])
    for p in [paths] if isinstance(paths, str | Path) else paths:
        p = Path(p)
        full = p if p.is_absolute() else folder / p
        files[full.resolve().relative_to(folder.resolve()).as_posix()] = _entry(full, append)
    _write_manifest(folder, man.get("kind", "files"), files)


def check_run_dir(out: str | Path, flag: str = "--out", kind: str = "run") -> Path:
    """The absolute run folder ``out`` if vddo may (re)place it: it does not exist, or it is an
    empty folder, or it is a folder vddo made of this ``kind`` holding exactly what its
    manifest lists, unchanged. Raise :class:`OutputError` otherwise; nothing is created."""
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
        if any(a.iterdir()):
            found = foreign_files(a)
            if found:
                raise OutputError(_foreign_message(flag, out, found), path=str(out))
            man = read_manifest(a)
            if man is None or man.get("kind") != kind:
                what = "nothing vddo recorded" if man is None else f"a vddo {man.get('kind')}"
                raise OutputError(
                    f"{flag} {str(out)!r} holds {what}, not a vddo {kind} folder; it is left "
                    f"untouched: give another {flag}",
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
    """A staging folder for the run folder ``out``; :meth:`commit` writes its manifest and
    renames it into place.

    Use as a context manager: an exception inside (a full disk, a signal) removes the staging
    folder and every parent folder this object created, and an :class:`OSError` becomes an
    :class:`OutputError` naming ``out``."""

    def __init__(self, out: str | Path, flag: str = "--out", kind: str = "run"):
        self.out = check_run_dir(out, flag, kind)
        self.flag, self.kind = flag, kind
        self.made: list[Path] = []
        self.tmp = None
        try:
            _makedirs(self.out.parent, self.made)
            self.tmp = _staging_dir(self, self.out)
            os.chmod(self.tmp, _mode(0o777))
        except BaseException as e:
            self._clean()
            if isinstance(e, OSError):
                raise _write_error(out, e) from None
            raise

    def __enter__(self) -> RunDir:
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self._clean()
            if issubclass(exc_type, OSError):
                raise _write_error(self.out, exc) from None
        return False

    def _clean(self) -> None:
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
        for d in reversed(self.made):  # only folders this run created, and only if empty
            with contextlib.suppress(OSError):
                d.rmdir()

    def commit(self) -> Path:
        """Write the manifest of the staged files, then move the staging folder to ``out``,
        replacing only a vddo folder of the same kind whose files are unchanged."""
        files = {
            p.relative_to(self.tmp).as_posix(): _entry(p)
            for p in sorted(self.tmp.rglob("*"))
            if p.is_file() and p.name != MARKER
        }
        _write_manifest(self.tmp, self.kind, files)
        check_run_dir(self.out, self.flag, self.kind)  # the file system may have changed
        old = None
        if self.out.exists():
            if is_vddo_dir(self.out):
                old = self.out.with_name(f".{self.out.name}.{os.getpid()}.old")
                self.out.rename(old)
            else:
                self.out.rmdir()  # empty (checked above); fails rather than deletes otherwise
        self.tmp.rename(self.out)
        self.tmp, self.made = None, []
        if old is not None and not foreign_files(old):  # still only vddo's own files
            shutil.rmtree(old)
        return self.out


def _staging_dir(owner: RunDir, out: Path) -> Path:
    """Create ``.<name>.<random>.staging`` beside ``out``, its path set on ``owner.tmp``
    *before* it is made: a signal the moment the folder exists still finds it to remove
    (``tempfile.mkdtemp`` returns the path only after making it)."""
    for _ in range(100):
        owner.tmp = out.parent / f".{out.name}.{secrets.token_hex(6)}.staging"
        try:
            os.mkdir(owner.tmp, 0o700)
            return owner.tmp
        except FileExistsError:  # someone else's: never ours to remove
            owner.tmp = None
    raise FileExistsError(f"no free staging folder name beside {out}")


def _makedirs(p: Path, made: list[Path]) -> list[Path]:
    """Create ``p`` and its missing parents (umask modes), each noted in ``made`` (outermost
    first) before it is made, so that a signal meanwhile still finds it to remove."""
    missing = []
    q = Path(p)
    while not q.exists() and q.parent != q:
        missing.append(q)
        q = q.parent
    for d in reversed(missing):
        made.append(d)
        os.mkdir(d, 0o777)  # masked by the umask
    return made


def check_files_dir(path: str | Path, flag: str) -> Path:
    """The absolute folder ``path`` if vddo may write files into it: absent, empty, or a vddo
    folder holding only the files its manifest lists, unchanged (files of the same names are
    replaced, nothing else is touched)."""
    a = Path(os.path.abspath(path))
    if a.exists() or a.is_symlink():
        if not a.is_dir():
            raise OutputError(f"{flag} {str(path)!r} exists and is not a folder", str(path))
        found = foreign_files(a) if any(a.iterdir()) else []
        if found:
            raise OutputError(_foreign_message(flag, path, found), path=str(path))
        if not os.access(a, os.W_OK | os.X_OK):
            raise OutputError(f"{flag} {str(path)!r} is not writable", str(path))
    else:
        parent = _existing_ancestor(a.parent)
        if not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(f"{flag} {str(path)!r}: {str(parent)!r} is not writable", str(path))
    return a


def prepare_files_dir(path: str | Path, flag: str, report: bool = False):
    """:func:`check_files_dir`, then create the folder (umask modes) and give it a manifest;
    files written into it are added with :func:`record`. With ``report``, also return the
    folders created (for :func:`remove_made`)."""
    a = check_files_dir(path, flag)
    made = _makedirs(a, [])
    try:
        if read_manifest(a) is None:
            _write_manifest(a, "files", {})
    except OSError as e:
        remove_made(a, made)
        raise _write_error(path, e) from None
    return (a, made) if report else a


def files_under(folder: Path) -> set[Path]:
    return {p for p in Path(folder).rglob("*") if p.is_file()}


def remove_made(folder: Path, made: list[Path]) -> None:
    """Remove the folders in ``made`` (created by vddo for ``folder``) where they hold nothing
    but vddo's empty manifest."""
    folder = Path(folder)
    if folder in made and files_under(folder) <= {folder / MARKER}:
        man = read_manifest(folder)
        if man is not None and not man["files"]:
            (folder / MARKER).unlink(missing_ok=True)
    for d in reversed(made):
        with contextlib.suppress(OSError):
            d.rmdir()


def remove_run_dir(path: Path) -> None:
    """Remove a run folder vddo has just written, if it still holds only its own files."""
    path = Path(path)
    if is_vddo_dir(path) and not foreign_files(path):
        shutil.rmtree(path, ignore_errors=True)
