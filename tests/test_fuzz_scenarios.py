"""Fuzzing `vddo run` with mutated valid scenarios (hypothesis).

Each case takes a shipped scenario (shortened to 50 ms), mutates one place of it — a value's
type, sign, NaN/inf, a huge or tiny number, a missing or extra key or table, a wrong shape, an
unknown name — writes it as TOML and runs the real command line. Whatever the mutation, the
outcome is one of:
- exit 0 (or 3, diverged) with a complete run folder whose summary is strict JSON;
- exit 2 with exactly one ``vddo: error:`` line and nothing written.
Never a traceback, a partial folder or a NaN in a JSON file.
"""

import contextlib
import copy
import io
import json
import math
import tempfile
import tomllib
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vddo import scenario
from vddo.cli.main import main
from vddo.sim.metrics import VERDICTS

BASES = [
    "planar3_joint_spiric",
    "planar3_cartesian_superellipse_holds",
    "double_pendulum_per_joint",
    "vertical1_human_interaction",
]


def _base(name: str) -> dict:
    raw = tomllib.loads((scenario.examples_dir() / f"{name}.toml").read_text())
    raw["simulation"]["t_final"] = 0.05
    return raw


def _paths(node, prefix=()):
    """Every key path of a parsed TOML document (tables, array entries and leaves)."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((*prefix, k))
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((*prefix, i))
            out += _paths(v, (*prefix, i))
    return out


ODD_VALUES = [
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    1e-308,
    1e-9,
    0,
    0.0,
    -1,
    -1.0,
    2**62,
    True,
    "",
    "nope",
    "joint9",
    [],
    [1.0],
    [1.0, 2.0, 3.0, 4.0, 5.0],
    [[1.0, 0.0], [0.0, 1.0]],
    ["a", 1],
    {},
    {"x": 1},
]


def _mutate(raw: dict, path: tuple, action: str, value) -> dict:
    doc = copy.deepcopy(raw)
    parent = doc
    for p in path[:-1]:
        parent = parent[p]
    key = path[-1]
    old = parent[key]
    if action == "delete":
        if isinstance(parent, list):
            parent.pop(key)
        else:
            del parent[key]
    elif action == "replace":
        parent[key] = value
    elif action == "negate" and isinstance(old, int | float) and not isinstance(old, bool):
        parent[key] = -old
    elif action == "scale" and isinstance(old, int | float) and not isinstance(old, bool):
        parent[key] = old * value if isinstance(value, float) else old
    elif action == "grow" and isinstance(old, list):
        parent[key] = [*old, old[-1] if old else 0.0]
    elif action == "shrink" and isinstance(old, list):
        parent[key] = old[:-1]
    elif action == "extra" and isinstance(old, dict):
        old["unexpected_key"] = value if not isinstance(value, dict) else 1
    elif action == "wrap":
        parent[key] = [old]
    else:
        parent[key] = value
    return doc


@st.composite
def mutated(draw, base: str):
    raw = _base(base)
    paths = _paths(raw)
    path = draw(st.sampled_from(paths))
    action = draw(
        st.sampled_from(["delete", "replace", "negate", "scale", "grow", "shrink", "extra", "wrap"])
    )
    value = draw(
        st.one_of(
            st.sampled_from(ODD_VALUES),
            st.floats(allow_nan=True, allow_infinity=True, width=64),
            st.floats(min_value=1e-12, max_value=1e12),
        )
    )
    doc = _mutate(raw, path, action, value)
    if draw(st.booleans()) and draw(st.integers(0, 9)) == 0:  # sometimes a second mutation
        more = _paths(doc)
        if more:
            doc = _mutate(
                doc, draw(st.sampled_from(more)), "replace", draw(st.sampled_from(ODD_VALUES))
            )
    return doc


def _refuse(name):
    raise ValueError(f"non-standard JSON constant {name}")


def check_one(doc: dict) -> int:
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        try:
            text = tomli_w.dumps(doc)
        except (TypeError, ValueError):  # not expressible in TOML: nothing to run
            return -1
        f = d / "s.toml"
        f.write_text(text)
        out = d / "out"
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(["run", str(f), "--out", str(out), "--quiet", "--no-record", "--no-figures"])
        e = err.getvalue()
        assert "Traceback" not in e, e
        left = sorted(p.name for p in d.iterdir())
        if rc == 2:
            assert e.startswith("vddo: error:") and e.count("\n") == 1, e
            assert left == ["s.toml"], left  # nothing written, no staging folder
        else:
            assert rc in (0, 3), (rc, e)
            assert left == ["out", "s.toml"], left
            names = {p.name for p in out.iterdir()}
            assert {".vddo-run", "summary.json", "trajectory.npz"} <= names, names
            s = json.loads((out / "summary.json").read_text(), parse_constant=_refuse)
            assert s["verdict"] in VERDICTS
            assert (rc == 3) == (s["verdict"] == "diverged")
        return rc


def _fuzz(base: str, n: int):
    outcomes = []

    @settings(
        max_examples=n,
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
        database=None,
    )
    @given(mutated(base))
    def run(doc):
        outcomes.append(check_one(doc))

    run()
    assert len(outcomes) >= n  # hypothesis ran every case
    assert 0 in outcomes and 2 in outcomes, outcomes  # both valid runs and refusals were seen
    return outcomes


@pytest.mark.parametrize("base", BASES)
def test_fuzz_mutated_scenarios(base):
    _fuzz(base, 80)  # 4 × 80 = 320 cases


@pytest.mark.slow
@pytest.mark.parametrize("base", BASES)
def test_fuzz_mutated_scenarios_long(base):
    _fuzz(base, 1300)  # 4 × 1300 = 5200 cases
