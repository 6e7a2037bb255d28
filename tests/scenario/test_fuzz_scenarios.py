"""Fuzzing `vddo run` with mutated valid scenarios (hypothesis).

Each case takes a shipped scenario (shortened to 50 ms), mutates one place of it — a value's
type, sign, NaN/inf, a huge or tiny number, a missing or extra key or table, a wrong shape, an
unknown name — writes it as TOML and runs the real command line. A second family (issue 20)
aims at the values the getters read: integers beyond 64 bits or below their range, NaN/inf
where floats are read, vectors of the wrong length, strings, tables or arrays inside arrays,
and arrays or inline tables nested up to 3000 deep, also at keys the example does not set
(seed, substeps, plant friction, locked joints...); those cases also run ``vddo check``.
Whatever the mutation, the outcome is one of:
- exit 0 (or 3, diverged; 4 not converged under --strict) with a complete run folder whose
  summary is strict JSON;
- exit 2 with exactly one ``vddo: error:`` line and nothing written.
Never a traceback, a partial folder or a NaN in a JSON file.
"""

import contextlib
import copy
import io
import math
import re
import tempfile
import tomllib
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vddo import scenario
from vddo.cli.commands import main
from vddo.sim.metrics import VERDICTS

from conftest import strict_load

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


# a deep value is a marker string in the document, replaced in the TOML text: tomli_w itself
# would recurse on 3000 levels
DEEP = re.compile(r'"@@deep-(array|table)-(\d+)@@"')


def _deep(kind: str, n: int) -> str:
    return f"@@deep-{kind}-{n}@@"


def _deepen(text: str) -> str:
    def nested(m):
        n = int(m.group(2))
        return "[" * n + "1.0" + "]" * n if m.group(1) == "array" else "{a = " * n + "1" + "}" * n

    return DEEP.sub(nested, text)


ODD = ["", "a\x00b", "\u202e\u00e9\u4e2d", True, -0.0, 5e-324, [], {}, {"a": {"b": []}}]
# keys the getters read that the examples mostly leave out, and the tables that hold values
INJECT = [
    ("simulation", "seed"),
    ("simulation", "substeps"),
    ("simulation", "noise_std"),
    ("simulation", "v0"),
    ("simulation", "plant", "viscous"),
    ("simulation", "plant", "coulomb"),
    ("simulation", "plant", "eps"),
    ("controller", "friction_compensation", "viscous"),
    ("controller", "friction_compensation", "coulomb"),
    ("robot", "locked_joints", "joint1"),
    ("robot", "base_pose"),
    ("robot", "q_default"),
    ("robot", "package_dirs"),
    ("robot", "ee_frame"),
]


def _hostile_value():
    """One class of hostile value, each class as likely as the others."""
    element = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True, width=64),
        st.integers(-(2**66), 2**66),
        st.sampled_from(["a", {}, {"x": 1.0}, [1.0], [[1.0]], True]),
    )
    beyond = st.integers(2**63, 2**80) | st.sampled_from([10**30, 10**400])
    classes = {
        "huge_int": st.one_of(beyond, beyond.map(lambda x: -x - 1), st.just(2**63 - 1)),
        "negative_int": st.integers(-(2**63), -1),
        "nonfinite": st.sampled_from([math.nan, math.inf, -math.inf]),
        "wrong_length": st.lists(st.floats(-10.0, 10.0), max_size=9),
        "element_types": st.lists(element, min_size=1, max_size=5),
        "deep": st.sampled_from(
            [_deep("array", n) for n in (5, 17, 600, 3000)]
            + [_deep("table", n) for n in (17, 3000)]
        ),
        "odd": st.sampled_from(ODD),
    }
    return st.sampled_from(list(classes)).flatmap(classes.get)


@st.composite
def value_mutated(draw, base: str):
    raw = _base(base)
    value = draw(_hostile_value())
    if draw(st.booleans()):  # a key the example sets: a leaf, an array entry or a table
        paths = [p for p in _paths(raw) if p[-1] not in ("t_final",)]
        return _mutate(raw, draw(st.sampled_from(paths)), "replace", value)
    *tables, key = draw(st.sampled_from(INJECT))
    node = raw
    for t in tables:
        if not isinstance(node.get(t), dict):
            node[t] = {}
        node = node[t]
    node[key] = value
    return raw


def _cli(argv) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    e = err.getvalue()
    assert "Traceback" not in e, e
    if rc == 2:
        assert e.startswith("vddo: error:") and e.count("\n") == 1, e
    return rc, e


def check_one(doc: dict, check: bool = False) -> int:
    """The outcome of ``vddo run`` on ``doc`` (and first of ``vddo check`` with ``check``)."""
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        try:
            text = _deepen(tomli_w.dumps(doc))
        except (TypeError, ValueError):  # not expressible in TOML: nothing to run
            return -1
        f = d / "s.toml"
        f.write_text(text)
        if check:
            rc, e = _cli(["check", str(f)])
            assert rc in (0, 2), (rc, e)
            assert sorted(p.name for p in d.iterdir()) == ["s.toml"]
        out = d / "out"
        rc, e = _cli(["run", str(f), "--out", str(out), "--quiet", "--no-record", "--no-figures"])
        left = sorted(p.name for p in d.iterdir())
        if rc == 2:
            assert left == ["s.toml"], left  # nothing written, no staging folder
        else:
            assert rc in (0, 3, 4), (rc, e)
            assert left == ["out", "s.toml"], left
            names = {p.name for p in out.iterdir()}
            assert {".vddo-run", "summary.json", "trajectory.npz"} <= names, names
            s = strict_load(out / "summary.json")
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


def _fuzz_values(base: str, n: int) -> list[int]:
    outcomes = []

    @settings(
        max_examples=n,
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
        database=None,
    )
    @given(value_mutated(base))
    def run(doc):
        outcomes.append(check_one(doc, check=True))

    run()
    assert len(outcomes) >= n
    assert outcomes.count(2) > n // 2, outcomes  # hostile values are mostly refusals
    return outcomes


@pytest.mark.parametrize("base", BASES)
def test_fuzz_hostile_values(base):
    _fuzz_values(base, 150)  # 4 × 150 = 600 cases, each through check and run


@pytest.mark.slow
@pytest.mark.parametrize("base", BASES)
def test_fuzz_hostile_values_long(base):
    _fuzz_values(base, 800)


@pytest.mark.parametrize("base", BASES)
def test_fuzz_mutated_scenarios(base):
    _fuzz(base, 80)  # 4 × 80 = 320 cases


@pytest.mark.slow
@pytest.mark.parametrize("base", BASES)
def test_fuzz_mutated_scenarios_long(base):
    _fuzz(base, 1300)  # 4 × 1300 = 5200 cases
