"""A TOML table being read: typed getters with one-line errors naming the file and key path, and
:meth:`Table.done`, which refuses unknown keys."""

from __future__ import annotations

import functools
import inspect
import math

import numpy as np

from vddo.exceptions import ScenarioError

_NUM = (int, float)
INT64 = (-(2**63), 2**63 - 1)  # what C and NumPy hold: the range of an integer key by default
MAX_DEPTH = 16  # tables and arrays inside each other; a scenario needs 4


class Table:
    """A TOML table being read: typed getters, and :meth:`done` refuses unknown keys.

    While :attr:`recorder` is a list, every key read is appended to it as (table path with array
    indices dropped, key, kind, default, choices): the scenario reference is generated from
    these records (:mod:`vddo.scenario.reference`)."""

    recorder: list | None = None

    def __init__(self, data, path: str, file: str):
        self.file, self.path = file, path
        if not isinstance(data, dict):
            self.fail("", f"must be a table, got {type(data).__name__}")
        self.data, self.used = data, set()

    def fail(self, key, msg, value=None):
        where = f"{self.path}.{key}" if self.path and key else (self.path or key or "<top>")
        if value is None and key in getattr(self, "data", {}):
            value = self.data[key]
        raise ScenarioError(f"{self.file}: [{where}] {msg}", file=self.file, key=where, value=value)

    def has(self, key):
        return key in self.data

    def get(
        self,
        key,
        kind,
        default=...,
        choices=None,
        check=None,
        desc="",
        bounds=INT64,
        size=None,
        per="",
    ):
        """The value of ``key`` of ``kind``: ``float``, ``int`` (within ``bounds``, inclusive),
        ``str``, ``bool``, another type, a tuple of them, ``"vector"``, ``"num_or_vector"`` or
        ``"gain"`` (arrays of ``size`` entries when given; ``per`` says what one is for)."""
        self.used.add(key)
        what = desc or _kind_name(kind)
        if kind is int and bounds != INT64 and not desc:
            what = _span(bounds)
        if Table.recorder is not None:
            Table.recorder.append((_generic(self.path), key, what, default, choices))
        if key not in self.data:
            if default is ...:
                self.fail(key, f"is required ({what})")
            return default
        val = self.data[key]
        if kind is float:
            ok = _finite_num(val)
            val = float(val) if ok else val
        elif kind is int:
            ok = isinstance(val, int) and not isinstance(val, bool)
        elif kind == "vector":
            ok = isinstance(val, list) and all(_finite_num(x) for x in val)
            val = np.array(val, float) if ok else val
        elif kind == "num_or_vector":
            if _finite_num(val):
                ok, val = True, float(val)
            else:
                ok = isinstance(val, list) and all(_finite_num(x) for x in val)
                val = np.array(val, float) if ok else val
        elif kind == "gain":  # a number, diagonal entries, or a square matrix (rows)
            if _finite_num(val):
                ok, val = True, float(val)
            elif isinstance(val, list) and val and all(_finite_num(x) for x in val):
                ok, val = True, np.array(val, float)
            elif (
                isinstance(val, list)
                and val
                and all(isinstance(r, list) and len(r) == len(val) for r in val)
                and all(_finite_num(x) for r in val for x in r)
            ):
                ok, val = True, np.array(val, float)
            else:
                ok = False
        else:
            ok = isinstance(val, kind)
        if not ok:
            self.fail(key, f"must be {what}, got {brief(val)}")
        if isinstance(val, int) and not isinstance(val, bool) and not bounds[0] <= val <= bounds[1]:
            self.fail(key, f"must be {desc or _span(bounds)}, got {brief(val)}")
        if isinstance(val, str) and "\x00" in val:
            self.fail(key, "contains a NUL character (\\u0000)")
        if size is not None and isinstance(val, np.ndarray):
            self._check_size(key, val, size, per, square=kind == "gain")
        if choices is not None and val not in choices:
            self.fail(key, f"is {brief(val)}; choices: {', '.join(map(repr, choices))}")
        if check is not None:
            msg = check(val)
            if msg:
                self.fail(key, f"{msg}, got {brief(val)}")
        return val

    def _check_size(self, key, val: np.ndarray, n: int, per: str, square: bool):
        what = f" ({per})" if per else ""
        if val.ndim == 2 and square and val.shape != (n, n):
            self.fail(key, f"is a {val.shape[0]}×{val.shape[1]} matrix; needs {n}×{n}{what}")
        if val.ndim == 1 and val.shape != (n,):
            self.fail(key, f"has {val.size} entries; needs {n}{what}")

    def numbers(self, key, default=..., desc=""):
        """A table of name → finite number (``locked_joints = {joint3 = 0.5}``); a value that is
        not a number is refused at its own key path."""
        val = self.get(key, dict, default=default, desc=desc or "a table of name = number")
        if val is default:
            return val
        sub = Table(val, f"{self.path}.{key}".strip("."), self.file)
        for k, x in val.items():
            if not _finite_num(x):
                sub.fail(k, f"must be a number, got {brief(x)}")
        return {k: float(x) for k, x in val.items()}

    def table(self, key, default=...):
        self.used.add(key)
        if Table.recorder is not None:
            Table.recorder.append((_generic(self.path), key, "table", default, None))
        if key not in self.data:
            if default is ...:
                self.fail(key, "is a required table")
            return (
                None
                if default is None
                else Table(default, f"{self.path}.{key}".strip("."), self.file)
            )
        return Table(self.data[key], f"{self.path}.{key}".strip("."), self.file)

    def tables(self, key):
        self.used.add(key)
        if Table.recorder is not None:
            Table.recorder.append((_generic(self.path), key, "array of tables", [], None))
        val = self.data.get(key, [])
        if not isinstance(val, list):
            self.fail(key, "must be an array of tables ([[...]])")
        return [
            Table(v, f"{self.path}.{key}[{i}]".strip("."), self.file) for i, v in enumerate(val)
        ]

    def done(self):
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            self.fail(unknown[0], f"unknown key; allowed here: {', '.join(sorted(self.used))}")


def _finite_num(x) -> bool:
    if not isinstance(x, _NUM) or isinstance(x, bool):
        return False
    try:  # an integer beyond a double (10**400) or NumPy's int64 (10**30) is converted first
        return math.isfinite(float(x))
    except OverflowError:
        return False


def _span(bounds) -> str:
    names = {INT64[0]: "−2⁶³", INT64[1]: "2⁶³ − 1"}
    lo, hi = (names.get(b, str(b)) for b in bounds)
    return f"an integer in [{lo}, {hi}]"


def brief(val, limit: int = 60) -> str:
    """``repr(val)`` cut to ``limit`` characters: an error stays one readable line whatever
    the value (a 400-digit integer, a long array)."""
    try:
        r = repr(val.tolist() if isinstance(val, np.ndarray) else val)
    except RecursionError:
        r = f"<a {type(val).__name__} nested too deeply>"
    return r if len(r) <= limit else r[: limit - 1] + "…"


def check_document(raw: dict, file: str, limit: int = MAX_DEPTH) -> None:
    """Refuse what no getter should meet, naming the key path: tables and arrays nested deeper
    than ``limit`` (``q0 = [[[[...]]]]``), and integers beyond 64 bits, which TOML itself
    forbids ("an integer that cannot be represented losslessly must be an error") but tomllib
    accepts. Iterative: the point is a depth a recursion would not survive."""
    stack = [(raw, "", 0)]
    while stack:
        node, path, depth = stack.pop()
        if depth > limit:
            _refuse(file, path, f"tables or arrays nested more than {limit} deep")
        items = node.items() if isinstance(node, dict) else ((None, v) for v in node)
        for i, (k, v) in enumerate(items):
            # a key of a table extends the path; an array's entries keep their key's path, but
            # for arrays of tables (constraint[1].target)
            sub = (f"{path}.{k}" if path else str(k)) if k is not None else path
            if isinstance(v, dict) and k is None:
                sub = f"{path}[{i}]"
            if isinstance(v, dict | list):
                stack.append((v, sub, depth + 1))
            elif isinstance(v, int) and not isinstance(v, bool) and not INT64[0] <= v <= INT64[1]:
                _refuse(
                    file,
                    sub,
                    f"is an integer of {v.bit_length()} bits, beyond TOML's 64-bit integers "
                    "(±9.2e18); write a float (1e30) if such a number is meant",
                )


def _refuse(file: str, path: str, msg: str):
    raise ScenarioError(f"{file}: [{path or '<top>'}] {msg}", file=file, key=path)


def _kind_name(kind):
    return {
        "gain": "a number, an array of diagonal entries or a square matrix (array of rows)",
        float: "a number",
        int: "an integer",
        str: "a string",
        bool: "true or false",
        "vector": "an array of numbers",
        "num_or_vector": "a number or an array",
    }.get(kind, getattr(kind, "__name__", str(kind)))


def positive(x):
    """A getter check: None if x > 0, else the complaint."""
    return None if x > 0 else "must be > 0"


def nonnegative(x):
    """A getter check: None if every entry is ≥ 0, else the complaint."""
    return None if np.all(np.asarray(x) >= 0) else "must be ≥ 0"


def _generic(path: str) -> str:
    """``constraint[1].x`` → ``constraint[].x``: the schema's table, not the instance."""
    import re

    return re.sub(r"\[\d+\]", "[]", path)


def default_of(obj, name: str):
    """The default of parameter ``name`` of a constructor or function: the scenario schema
    takes its defaults from the objects it builds, so each is defined once."""
    return _parameters(obj)[name].default


@functools.cache
def _parameters(obj):
    """``inspect.signature(obj).parameters``, once per object: a scenario's build asks for
    about 200 defaults, and a class's signature costs about 0.1 ms each time (a third of a
    sweep point's build, issue 24)."""
    return inspect.signature(obj).parameters
