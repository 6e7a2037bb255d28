"""Key paths into a parsed scenario: ``constraint[1].target`` names the ``target`` of the second
``[[constraint]]``. ``vddo sweep --vary`` and :func:`vddo.rollout`'s ``overrides`` set values
through them on the raw TOML document, before it is built."""

from __future__ import annotations

import re
from typing import Any

from vddo.exceptions import ConfigError

_SEG = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")
MISSING = object()
"""What :func:`lookup` returns for a path that names no value (yet)."""


def parse_path(text: str, what: str = "--vary") -> list[str | int]:
    """``constraint[1].target`` → ["constraint", 1, "target"] (ConfigError on bad syntax, with
    ``key``; ``what`` names the option or argument in the message)."""
    out: list[str | int] = []
    if not isinstance(text, str) or not text:
        raise ConfigError(f"{what}: empty key path {text!r}", key=text)
    for seg in text.split("."):
        m = _SEG.match(seg)
        if not m:
            raise ConfigError(
                f"{what}: bad key path {text!r} at {seg!r}: use names and [i], e.g. "
                "simulation.q0[0] or constraint[1].target",
                key=text,
            )
        out.append(m.group(1))
        out += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    return out


def lookup(raw: dict, path: str, what: str = "--vary") -> Any:
    """The value at ``path`` of a parsed scenario, or :data:`MISSING` where the path names no
    value (a key the document does not have, an index past an array's end)."""
    node: Any = raw
    for k in parse_path(path, what):
        if isinstance(k, int):
            if not isinstance(node, list) or k >= len(node):
                return MISSING
            node = node[k]
        else:
            if not isinstance(node, dict) or k not in node:
                return MISSING
            node = node[k]
    return node


def _known_table(keys: list[str | int]) -> bool:
    """Whether ``keys`` (names only, no index) name a table of the scenario reference
    (:data:`vddo.scenario.reference.MEANINGS`), e.g. ``simulation.mujoco``."""
    if not all(isinstance(k, str) for k in keys):
        return False
    from vddo.scenario.reference import MEANINGS

    return ".".join(str(k) for k in keys) in {table for table, _ in MEANINGS}


def apply(raw: dict, path: str, value: Any, what: str = "--vary") -> None:
    """Set ``path`` of a parsed scenario to ``value`` (the key must exist, be a new leaf of an
    existing table, or lie in a table of the scenario reference that the document leaves out,
    which is then created; ConfigError with ``key`` and ``choices``, the keys or indices
    there)."""
    keys = parse_path(path, what)
    node: Any = raw
    for i, k in enumerate(keys):
        last = i == len(keys) - 1
        if isinstance(k, int):
            if not isinstance(node, list) or k >= len(node):
                n = len(node) if isinstance(node, list) else 0
                raise ConfigError(
                    f"{what} {path!r}: no entry [{k}] there", key=path, choices=list(range(n))
                )
            if last:
                node[k] = value
            else:
                node = node[k]
        else:
            if (
                isinstance(node, dict)
                and k not in node
                and not last
                and _known_table(keys[: i + 1])
            ):
                node[k] = {}  # a table the document leaves out (e.g. [simulation.mujoco])
            if not isinstance(node, dict) or (k not in node and not last):
                keys_there = sorted(node) if isinstance(node, dict) else []
                raise ConfigError(
                    f"{what} {path!r}: no key {k!r} there", key=path, choices=keys_there
                )
            if last:
                node[k] = value
            else:
                node = node[k]
