"""What the regression pins hold (tests/pins/*.json) and how each is computed: one function per
pin, read by tests/reproduce/test_pins.py and written only by this script, deliberately:

    python tests/pin_cases.py NAME [NAME ...]     # or --all; prints each changed figure

Say why in the commit that changes a pin file.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

PINS = Path(__file__).parent / "pins"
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


def _example(name: str) -> Callable[[], dict]:
    def run() -> dict:
        from vddo import scenario

        sc = scenario.load(name)
        s = sc.summarize(sc.run())
        return {k: s.get(k) for k in FIELDS}

    return run


def _zda_letter() -> dict:
    from vddo.reproduce import zda_letter

    table = zda_letter.as_json(zda_letter.run())
    cell = table["superellipse"]["VDDO"]  # round-off driven (docs/reproductions.md): its count
    table["superellipse"]["VDDO"] = {"incomputable": cell["incomputable"]}
    return table


def _zda_interaction() -> dict:
    from vddo.reproduce import zda_interaction as zi

    return {k: zi.after_release(r) for k, r in zi.run().items()}


def _garofalo() -> dict:
    from vddo.reproduce import garofalo

    return garofalo.as_json(garofalo.run_all())


def cases() -> dict[str, Callable[[], dict]]:
    """Pin name → the function computing its figures."""
    from vddo import scenario

    out = {f"example_{n}": _example(n) for n in scenario.example_names()}
    out.update(zda_letter=_zda_letter, zda_interaction=_zda_interaction, garofalo=_garofalo)
    return out


def strict(value: dict) -> dict:
    """As a pin file holds it: strict JSON (NaN → null), the types a file read back has."""
    from vddo.outputs import dumps

    return json.loads(dumps(value))


def write(name: str) -> list[str]:
    """Compute pin ``name`` and write it; the figures that changed, as lines."""
    new = strict(cases()[name]())
    f = PINS / f"{name}.json"
    old = json.loads(f.read_text()) if f.exists() else None
    f.write_text(json.dumps(new, indent=1, sort_keys=True) + "\n")
    if old is None:
        return [f"{name}: new"]
    return [f"{name}.{k}: {old.get(k)!r} → {v!r}" for k, v in new.items() if old.get(k) != v]


def main(argv: list[str]) -> int:
    known = cases()
    names = sorted(known) if argv == ["--all"] else argv
    unknown = [n for n in names if n not in known]
    if not names or unknown:
        print(
            f"usage: python tests/pin_cases.py NAME ... | --all; unknown: {unknown}; known: "
            f"{', '.join(sorted(known))}",
            file=sys.stderr,
        )
        return 2
    for n in names:
        print("\n".join(write(n)) or f"{n}: unchanged")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    raise SystemExit(main(sys.argv[1:]))
