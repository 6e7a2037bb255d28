"""The generic first try of issue 21 on every example-robot-data robot: every 1-DOF joint held but
one (the first of the longest chain with finite limits), a circle on that joint, no gains, no
postures, no predict, 6 s. Each robot must converge, or be refused before the run with one line;
none may diverge silently or end in a traceback.

``python tests/first_try.py [NAME ...]`` prints one line per robot and the counts;
``tests/scenario/test_first_try.py`` runs it (slow).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

SCENARIO = """name = "first_try_{name}"
[robot]
name = "{name}"
{fixed}
[[constraint]]
type = "joints"
joints = "*"
except = ["{joint}"]
[nullspace]
type = "phase"
coordinate = {{ type = "joint", joint = "{joint}" }}
[orbit]
type = "circle"
[law]
type = "zda"
[simulation]
t_final = 6.0
"""


def free_joint(name: str) -> tuple[str | None, bool, str]:
    """(the joint to leave free, whether the base floats, why none) for robot ``name``."""
    from vddo.model import Robot

    try:
        r = Robot.load(name, fixed_base=True)
    except Exception as e:  # any failure is the robot's outcome
        try:
            r = Robot.load(name)
        except Exception:
            return None, False, " ".join(str(e).split())[:200]
        floating = False
    else:
        floating = True
    m = r.model
    for f in r.tip_frames():
        j = m.frames[r.frame_id(f)].parentJoint
        chain = []
        while j > 0:
            chain.append(j)
            j = m.parents[j]
        for j in reversed(chain):
            if m.nqs[j] == 1 and m.nvs[j] == 1:
                return m.names[j], floating, ""
    return None, floating, "no 1-DOF joint"


def try_robot(name: str, folder: Path) -> tuple[str, str]:
    """(outcome, detail): converged / not_converged / refused / diverged / traceback / ..."""
    joint, floating, why = free_joint(name)
    if joint is None:
        return "no_joint", why
    f = folder / f"{name}.toml"
    fixed = "fixed_base = true" if floating else ""
    f.write_text(SCENARIO.format(name=name, joint=joint, fixed=fixed))
    out = folder / f"run_{name}"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "vddo.cli",
            "run",
            str(f),
            "--out",
            str(out),
            "--quiet",
            "--no-record",
            "--no-figures",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    if "Traceback" in p.stderr:
        return "traceback", p.stderr.strip().splitlines()[-1]
    if p.returncode == 2:
        lines = [x for x in p.stderr.splitlines() if x.startswith("vddo: error:")]
        return ("refused" if len(lines) == 1 else "bad_error"), (lines or [p.stderr])[0][:300]
    if not (out / "summary.json").is_file():
        return f"exit_{p.returncode}", p.stderr[-300:]
    s = json.loads((out / "summary.json").read_text())
    said = s["verdict"] == "converged" or f"vddo: warning: {s['verdict']}" in p.stderr
    detail = "; ".join(s["reasons"])[:300]
    return (s["verdict"] if said else "silent_" + s["verdict"]), detail


def main(names=None) -> Counter:
    from vddo.model.resources import erd_names

    names = names or erd_names()
    counts = Counter()
    with tempfile.TemporaryDirectory() as tmp:
        for n in names:
            outcome, detail = try_robot(n, Path(tmp))
            counts[outcome] += 1
            print(f"{n:28s} {outcome:14s} {detail}", flush=True)
    print(dict(counts))
    return counts


if __name__ == "__main__":
    main(sys.argv[1:] or None)
