"""Regression pins: every example's summary figures and the reproductions' tables, pinned to the
values they had when a restructuring began (relative 1e-6), so that a move or a new backend that
changes a number is seen at once. The pins are written only by ``python tests/pin_cases.py
NAME`` (deliberately, saying why in the commit); a missing pin fails here.

The VDDO super-ellipse cell of the letter's table is round-off driven (docs/reproductions.md) and
is pinned only in its count of incomputable trials."""

import json
import math

import pytest
from pin_cases import PINS, cases, strict

from vddo import scenario

# the pins are the compiled loop's figures (the Python loop equals them to round-off, which
# the chaotic TALOS and Garofalo cases amplify past 1e-6)
pytestmark = pytest.mark.core
CASES = cases()


def _close(a, b, path="") -> None:
    if isinstance(a, dict):
        assert set(a) == set(b), (path, sorted(set(a) ^ set(b)))
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        # abs_tol: a figure at round-off (a constraint held to 1e-11) differs in its leading
        # digits between CPUs (seen: 1.08215e-11 against 1.08221e-11 on the Garofalo table)
        assert math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-12), (path, a, b)
    else:
        assert a == b, (path, a, b)


def _check(name: str) -> None:
    f = PINS / f"{name}.json"
    if not f.exists():
        pytest.fail(f"no pin {f.name}: write it deliberately with python tests/pin_cases.py {name}")
    _close(strict(CASES[name]()), json.loads(f.read_text()), name)


@pytest.mark.parametrize("name", scenario.example_names())
def test_example_summary_pinned(name):
    _check(f"example_{name}")


def test_zda_letter_table_pinned():
    _check("zda_letter")


def test_zda_interaction_table_pinned():
    _check("zda_interaction")


def test_garofalo_table_pinned():
    _check("garofalo")


def test_every_pin_file_has_its_case():
    """A pin file whose example or table is gone is stale."""
    assert sorted(p.stem for p in PINS.glob("*.json")) == sorted(CASES)
