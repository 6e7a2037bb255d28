"""A TOML table being read: typed getters with one-line errors naming the file and key path, and
:meth:`Table.done`, which refuses unknown keys."""

from __future__ import annotations

import inspect

import numpy as np

from vddo.exceptions import ScenarioError

_NUM = (int, float)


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

    def get(self, key, kind, default=..., choices=None, check=None, desc=""):
        self.used.add(key)
        if Table.recorder is not None:
            Table.recorder.append(
                (_generic(self.path), key, desc or _kind_name(kind), default, choices)
            )
        if key not in self.data:
            if default is ...:
                self.fail(key, f"is required ({desc or _kind_name(kind)})")
            return default
        val = self.data[key]
        if kind is float:
            ok = isinstance(val, _NUM) and not isinstance(val, bool) and np.isfinite(val)
            val = float(val) if ok else val
        elif kind is int:
            ok = isinstance(val, int) and not isinstance(val, bool)
        elif kind == "vector":
            ok = isinstance(val, list) and all(
                isinstance(x, _NUM) and not isinstance(x, bool) and np.isfinite(x) for x in val
            )
            val = np.array(val, float) if ok else val
        elif kind == "num_or_vector":
            if isinstance(val, _NUM) and not isinstance(val, bool):
                ok, val = bool(np.isfinite(val)), float(val)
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
            self.fail(key, f"must be {desc or _kind_name(kind)}, got {val!r}")
        if choices is not None and val not in choices:
            self.fail(key, f"is {val!r}; choices: {', '.join(map(repr, choices))}")
        if check is not None:
            msg = check(val)
            if msg:
                self.fail(key, f"{msg}, got {val!r}")
        return val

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
    return isinstance(x, _NUM) and not isinstance(x, bool) and bool(np.isfinite(x))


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
    return inspect.signature(obj).parameters[name].default
