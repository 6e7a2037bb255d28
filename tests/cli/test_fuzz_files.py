"""Fuzzing the files vddo reads besides scenarios (issue 20): URDFs and trajectory ``.npz`` files.

URDF: the planar arm's URDF mutated in one place — an element dropped or duplicated, an attribute
value replaced (NaN, inf, a huge or negative number, text, an empty string, non-UTF-8 bytes, a
name already taken), a byte flipped or the file cut — loaded by ``vddo inspect`` and run by a
scenario naming it. npz: a run's ``trajectory.npz`` cut, with bytes flipped, an array replaced
by one of another shape, dtype or rank, dropped, or the meta replaced — re-rendered by
``vddo view``. Whatever the mutation: exit 0 (3 or 4 for a run), or exit 2 with one
``vddo: error:`` line and nothing written; never a traceback.
"""

import contextlib
import io
import json
import re
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vddo import scenario
from vddo.cli.commands import main
from vddo.model import urdf_dir

URDF = (urdf_dir() / "planar_3dof.urdf").read_text()
GOOD = (scenario.examples_dir() / "planar3_joint_spiric.toml").read_text()
ATTR = re.compile(r'(\w+)="([^"]*)"')
VALUES = ["nan", "inf", "-1", "1e308", "", "x", "0 0", "1 2 3 4", "link1", "joint1", "\xff\xfe"]


def _run(argv) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, err.getvalue()


def _one_line_or_ok(rc: int, err: str, ok=(0,)) -> None:
    assert "Traceback" not in err, err
    if rc == 2:
        lines = [x for x in err.splitlines() if x.startswith("vddo: error:")]
        assert len(lines) == 1, err
    else:
        assert rc in ok, (rc, err)


@st.composite
def urdf_mutation(draw):
    kind = draw(st.sampled_from(["attr", "drop", "dup", "flip", "cut"]))
    text = URDF
    if kind == "attr":
        spots = list(ATTR.finditer(text))
        m = spots[draw(st.integers(0, len(spots) - 1))]
        v = draw(st.sampled_from(VALUES))
        text = text[: m.start(2)] + v + text[m.end(2) :]
        return (
            text.encode("utf-8", "surrogateescape")
            if "\xff" not in v
            else (
                text.replace("\xff\xfe", "").encode()[: m.start(2)]
                + b"\xff\xfe"
                + text.replace("\xff\xfe", "").encode()[m.start(2) :]
            )
        )
    if kind in ("drop", "dup"):
        tags = list(
            re.finditer(
                r"<(link|joint|inertial|origin|axis|limit|mass|visual)\b[^>]*?(/>|>.*?</\1>)",
                text,
                re.S,
            )
        )
        m = tags[draw(st.integers(0, len(tags) - 1))]
        piece = m.group(0)
        text = text[: m.start()] + ("" if kind == "drop" else piece + piece) + text[m.end() :]
        return text.encode()
    data = bytearray(text.encode())
    i = draw(st.integers(0, len(data) - 1))
    if kind == "flip":
        data[i] ^= 1 << draw(st.integers(0, 7))
        return bytes(data)
    return bytes(data[:i])


@settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(urdf_mutation())
def test_fuzz_urdf(data):
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "arm.urdf").write_bytes(data)
        rc, err = _run(["inspect", str(d / "arm.urdf")])
        _one_line_or_ok(rc, err)
        (d / "s.toml").write_text(
            GOOD.replace('name = "planar_3dof"', 'urdf = "arm.urdf"').replace(
                "t_final = 12.0", "t_final = 0.05"
            )
        )
        out = d / "run"
        rc, err = _run(["run", str(d / "s.toml"), "--out", str(out), "--quiet", "--no-figures"])
        _one_line_or_ok(rc, err, ok=(0, 3))
        if rc == 2:
            assert not out.exists()
        else:
            assert (out / "summary.json").is_file()


@pytest.fixture(scope="module")
def good_npz(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    assert (
        main(
            [
                "run",
                "planar3_joint_spiric",
                "--out",
                str(d / "r"),
                "--quiet",
                "--t-final",
                "0.2",
                "--no-record",
                "--no-figures",
            ]
        )
        == 0
    )
    return (d / "r" / "trajectory.npz").read_bytes()


def _arrays(raw: bytes) -> dict:
    with tempfile.NamedTemporaryFile(suffix=".npz") as f:
        f.write(raw)
        f.flush()
        with np.load(f.name) as z:
            return {k: z[k] for k in z.files}


@st.composite
def npz_mutation(draw, raw: bytes):
    kind = draw(st.sampled_from(["cut", "flip", "shape", "dtype", "drop", "meta", "rank"]))
    if kind == "cut":
        return raw[: draw(st.integers(0, len(raw) - 1))]
    if kind == "flip":
        b = bytearray(raw)
        i = draw(st.integers(0, len(b) - 1))
        b[i] ^= 1 << draw(st.integers(0, 7))
        return bytes(b)
    a = _arrays(raw)
    key = draw(st.sampled_from(sorted(a)))
    if kind == "drop":
        a.pop(key)
    elif kind == "shape":
        a[key] = np.zeros((draw(st.integers(0, 5)), draw(st.integers(1, 7))))
    elif kind == "dtype":
        a[key] = np.array(["x"] * 3) if draw(st.booleans()) else a[key].astype(np.complex128)
    elif kind == "rank":
        a[key] = np.zeros((2, 2, 2)) if draw(st.booleans()) else np.float64(1.0)
    else:
        m = json.loads(str(a["meta"]))
        choice = draw(st.sampled_from(["list", "dt", "text", "file", "overrides", "ticks"]))
        if choice == "list":
            a["meta"] = np.array("[1, 2]")
        elif choice == "text":
            a["meta"] = np.array("not json {")
        else:
            field = {
                "dt": "dt",
                "file": "file",
                "overrides": "overrides",
                "ticks": "incomputable_ticks",
            }[choice]
            m[field] = draw(st.sampled_from([None, -1.0, "x", [1], {"a": 1}, 1e308]))
            if choice == "file":
                m.pop("scenario_text", None)
            a["meta"] = np.array(json.dumps(m))
    buf = io.BytesIO()
    np.savez(buf, **a)
    return buf.getvalue()


@settings(
    max_examples=80,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(data=st.data())
def test_fuzz_npz(good_npz, data):
    raw = data.draw(npz_mutation(good_npz))
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "t.npz").write_bytes(raw)
        out = d / "out"
        rc, err = _run(["view", str(d / "t.npz"), "--out", str(out), "--no-record"])
        _one_line_or_ok(rc, err)
        if rc == 2:
            assert not out.exists() or not any(p for p in out.iterdir() if p.name != ".vddo-run")


def test_a_valid_npz_zip_of_garbage_is_one_line(tmp_path, capsys):
    f = tmp_path / "z.npz"
    with zipfile.ZipFile(f, "w") as z:
        z.writestr("q.npy", b"\x93NUMPY garbage")
    assert main(["view", str(f), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.count("\n") == 1 and not (tmp_path / "o").exists()
