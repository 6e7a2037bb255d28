"""The package's layers import one way (docs/architecture.md): a test over every import statement
of every module (read with ast, function-level imports included), and over the module graph for
cycles. Imports under ``if TYPE_CHECKING:`` are annotations only and do not count."""

import ast
from pathlib import Path

import pytest

import vddo

PKG = Path(vddo.__file__).resolve().parent

# rank of each layer: a module may import its own layer and layers of lower rank only
RANKS = {
    "exceptions": 0,
    "outputs": 0.5,  # file safety; uses the exceptions
    "core": 0.75,  # the compiled core (C++ on Pinocchio); its wrapper imports nothing of vddo
    "model": 1,
    "task": 2,
    "phase": 2,
    "dynamics": 2,
    "control": 3,
    "plant": 3,
    "sim": 4,
    "scenario": 5,
    "viz": 5,
    "reproduce": 6,
    "analysis": 6,
    "cli": 7,
}


def _modules() -> dict[str, Path]:
    mods = {}
    for p in PKG.rglob("*.py"):
        rel = p.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = p
    return mods


MODULES = _modules()


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported vddo module) for every import in the file."""
    tree = ast.parse(path.read_text())
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and _is_type_checking(node):
            for sub in ast.walk(node):
                skip.add(id(sub))
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("vddo")]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("vddo"):
            for a in node.names:  # `from vddo import scenario` imports the module vddo.scenario
                sub = f"{node.module}.{a.name}"
                out.append((node.lineno, sub if sub in MODULES else node.module))
    return out


def test_every_layer_is_known():
    layers = {_layer(m) for m in MODULES} - {None}
    assert layers <= set(RANKS), sorted(layers - set(RANKS))


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "vddo"))
def test_imports_follow_the_layer_rule(module):
    mine = _layer(module)
    bad = []
    for line, target in _imports(MODULES[module]):
        theirs = _layer(target)
        if target == "vddo":
            bad.append((line, target, "the public API is for users, not for the package itself"))
        elif theirs != mine and RANKS[theirs] >= RANKS[mine]:
            bad.append((line, target, f"{mine} (rank {RANKS[mine]}) may not import {theirs}"))
    assert not bad, bad


def test_no_import_cycles():
    graph = {m: {t for _, t in _imports(p) if t in MODULES and t != m} for m, p in MODULES.items()}
    # a package's __init__ re-exports its modules; importing a module runs its package first
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == "open":
                cycle = [*stack[stack.index(t) :], t]
                if not all(c == t or c.startswith(t + ".") or t.startswith(c + ".") for c in cycle):
                    raise AssertionError(f"import cycle: {' -> '.join(cycle)}")
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_no_module_is_over_430_lines():
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > 430}
    assert not long, long


# the compiled core's C++ (headers per concept, docs/architecture.md) is held to the same cap
CPP_FILES = sorted(p for ext in ("cpp", "hpp", "h") for p in (PKG / "core").rglob(f"*.{ext}"))


def test_no_cpp_file_is_over_430_lines():
    assert CPP_FILES, "no C++ found under vddo/core/"
    long = {p.name: n for p in CPP_FILES if (n := len(p.read_text().splitlines())) > 430}
    assert not long, long


def test_public_api():
    for name in vddo.__all__:
        assert hasattr(vddo, name), name
    for name in (
        "Robot",
        "ConstraintMap",
        "JointOffset",
        "FramePosition",
        "FramePlanarAngle",
        "TaskState",
        "TaskController",
        "ConstraintPD",
        "EnergyLaw",
        "PhaseNullSpaceLaw",
        "ZDAVDDO",
        "VDDO",
        "VDDOIR",
        "SpiricSection",
        "Plant",
        "Simulator",
        "Trajectory",
        "load_scenario",
        "DivergenceError",
    ):
        assert name in vddo.__all__, name


@pytest.mark.parametrize(
    "name",
    [
        "planar3_joint_spiric",
        "panda_line_energy",
        "double_pendulum_per_joint",
        "planar3_two_joints_antiphase",
    ],
)
def test_logs_follow_the_declared_schema(name):
    """What each controller logs is declared in vddo.control.logs (name, shape, writer)."""
    from vddo import scenario
    from vddo.control.logs import SCHEMA

    sc = scenario.load(name)
    tr = sc.run(t_final=0.05)
    m = sc.cmap.m if sc.cmap is not None else None
    k = len(sc.orbits)
    coupling = getattr(getattr(sc.controller, "nullspace", None), "coupling", None)
    pairs = len(coupling.pairs) if hasattr(coupling, "pairs") else None
    parts = [type(sc.controller).__name__]
    for attr in ("constraint", "nullspace"):
        if hasattr(sc.controller, attr):
            parts.append(type(getattr(sc.controller, attr)).__name__)
    for key, arr in tr.logs.items():
        field = SCHEMA[key]  # an undeclared name fails here
        assert set(field.writers) & set(parts), (key, field.writers, parts)
        want = {"m": (m,), "k": (k,), "p": (pairs,), (): ()}[field.shape]
        if field.shape == "k" and k <= 1 and type(sc.controller).__name__ != "JointPhaseController":
            want = ()  # a 1-D null space (one phase coordinate, or energy): a scalar
        assert arr.shape[1:] == want, (key, arr.shape)


def test_scenario_reference_is_the_loaders():
    """docs/scenario.md is what the loader reads (regenerate with
    `python -m vddo.scenario.reference > docs/scenario.md`): a key added to the loader or to the
    reference alone fails here."""
    from vddo.scenario.reference import generate

    page = (PKG.parent / "docs" / "scenario.md").read_text()
    assert generate() == page
