"""Regression pins: every example's summary figures and the reproductions' tables, pinned to the
values they had when a restructuring began (relative 1e-6), so that a move or a new backend that
changes a number is seen at once. Regenerate deliberately with ``VDDO_UPDATE_PINS=1 pytest
tests/test_pins.py`` and say why in the commit.

The VDDO super-ellipse cell of the letter's table is round-off driven (docs/reproductions.md) and
is pinned only in its count of incomputable trials."""

import json
import math
import os
from pathlib import Path

import pytest

from vddo import scenario
from vddo.outputs import dumps

# the pins are the compiled loop's figures (the Python loop equals them to round-off, which
# the chaotic TALOS and Garofalo cases amplify past 1e-6)
pytestmark = pytest.mark.core
PINS = Path(__file__).parent / "pins"
UPDATE = os.environ.get("VDDO_UPDATE_PINS") == "1"
FIELDS = (
    "orbit_rmse",
    "orbit_distance_rms",
    "constraint_error_final",
    "energy_error_final",
    "max_effort_ratio",
    "incomputable_ticks",
    "sim_seconds",
    "verdict",
)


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


def _check(name: str, got) -> None:
    f = PINS / f"{name}.json"
    got = json.loads(dumps(got))  # strict (NaN → null), the same types as a file read back
    if UPDATE or not f.exists():
        f.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
        if not UPDATE:
            pytest.fail(f"pin {f.name} was missing and has been written; run again")
    _close(got, json.loads(f.read_text()), name)


@pytest.mark.parametrize("name", scenario.example_names())
def test_example_summary_pinned(name):
    sc = scenario.load(name)
    s = sc.summarize(sc.run())
    _check(f"example_{name}", {k: s.get(k) for k in FIELDS})


def test_zda_letter_table_pinned():
    from vddo.reproduce import zda_letter

    table = zda_letter.as_json(zda_letter.run())
    cell = table["superellipse"]["VDDO"]
    table["superellipse"]["VDDO"] = {"incomputable": cell["incomputable"]}
    _check("zda_letter", table)


def test_zda_interaction_table_pinned():
    from vddo.reproduce import zda_interaction as zi

    res = zi.run()
    _check("zda_interaction", {k: zi.after_release(r) for k, r in res.items()})


def test_garofalo_table_pinned():
    from vddo.reproduce import garofalo

    _check("garofalo", garofalo.as_json(garofalo.run_all()))
