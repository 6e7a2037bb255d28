"""Start-up of the ``vddo`` command: ``import vddo`` loads no heavy module, its lazy names are the
ones it declares, and a signal while the command's modules still load (Pinocchio, NumPy, the
compiled core) ends with one line on stderr and the signal's exit code, as it does later on."""

import ast
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import vddo

HEAVY = ("numpy", "pinocchio", "matplotlib", "meshcat", "dask", "scipy")


def _vddo_command() -> list[str]:
    """The installed console script (what a user runs), else ``python -m vddo.cli``."""
    script = Path(sys.executable).with_name("vddo")
    return [str(script)] if script.exists() else [sys.executable, "-m", "vddo.cli"]


@pytest.mark.parametrize("module", ["vddo", "vddo.cli"])
def test_import_loads_no_heavy_module(module):
    code = f"import sys, {module}; print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_lazy_names_are_the_declared_imports():
    """Each name of the TYPE_CHECKING block of vddo/__init__.py is served lazily from the module
    it is imported from there, under the same attribute, and is the object that module holds."""
    tree = ast.parse(Path(vddo.__file__).read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.dump(n))
    declared = {}
    for node in ast.walk(block):
        if isinstance(node, ast.ImportFrom):
            for a in node.names:
                declared[a.asname or a.name] = (node.module, a.name)
    served = {n: (m, vddo._RENAMED.get(n, n)) for n, m in vddo._LAZY.items()}
    assert served == declared
    lazy_or_eager = set(declared) | {n for n in vddo.__all__ if n.endswith("Error")}
    assert set(vddo.__all__) == lazy_or_eager
    import importlib

    for name, (module, attr) in declared.items():
        assert getattr(vddo, name) is getattr(importlib.import_module(module), attr), name


def _caught(pid: int, sig: int) -> bool:
    """Whether the process has a handler installed for ``sig`` (Linux: SigCgt of its status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
    return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/<pid>/status")
@pytest.mark.parametrize(
    "sig, after, code, line",
    [
        (signal.SIGINT, None, 130, "vddo: interrupted (nothing written)"),
        (signal.SIGINT, 0.05, 130, "vddo: interrupted (nothing written)"),
        (signal.SIGINT, 0.3, 130, "vddo: interrupted (nothing written)"),
        (signal.SIGTERM, None, 143, "vddo: stopped by SIGTERM (nothing written)"),
    ],
)
def test_signal_during_start_is_one_line(tmp_path, sig, after, code, line):
    """The signal goes ``after`` seconds from the start, never before the entry point has
    installed its handlers (SIGTERM caught: the interpreter's own start-up, about 35 ms of the
    site module, runs before any vddo code can), so a loaded machine only delays it. With
    ``after`` None it goes as soon as the handlers are in (that they come before NumPy and
    Pinocchio is :func:`test_the_entry_point_installs_its_handlers_before_the_heavy_imports`:
    polling the child's maps from here races it on a loaded machine)."""
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    t0 = time.monotonic()
    p = subprocess.Popen(
        [*_vddo_command(), "run", "--no-record", "--no-figures", "--quiet", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        while not _caught(p.pid, signal.SIGTERM):
            assert p.poll() is None, p.communicate()
            assert time.monotonic() - t0 < 60, "the entry point never installed its handlers"
            time.sleep(0.001)
        if after is not None:
            time.sleep(max(0.0, t0 + after - time.monotonic()))
        assert p.poll() is None, "the run ended before the signal"
        p.send_signal(sig)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert err.splitlines() == [line], err
    assert p.returncode == code
    assert not out.exists()


@pytest.mark.slow
def test_bench_studies_figures():
    """``vddo bench --only studies`` gives its three budgeted figures, each the ratio of the
    times it reports beside it."""
    from vddo.cli.bench import BUDGETS, run_bench

    figs = run_bench(quick=True, only=("studies",))
    for name, (num, den) in {
        "e2e_bare_over_import_pinocchio": ("e2e_bare_seconds", "import_pinocchio_seconds"),
        "e2e_default_over_import_pinocchio": ("e2e_default_seconds", "import_pinocchio_seconds"),
        "summarize_over_run_default": ("summarize_default_ms", "run_default_ms"),
    }.items():
        assert name in BUDGETS
        assert figs[name]["value"] == pytest.approx(figs[num]["value"] / figs[den]["value"])
        assert figs[den]["value"] > 0
    # a run imports Pinocchio and then does more
    assert figs["e2e_bare_over_import_pinocchio"]["value"] > 1
    assert figs["e2e_default_seconds"]["value"] > figs["e2e_bare_seconds"]["value"]


def test_the_entry_point_installs_its_handlers_before_the_heavy_imports():
    """The console script's module loads neither NumPy nor Pinocchio before main() runs."""
    code = "import sys, vddo.cli; print(sorted({'numpy', 'pinocchio'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out


@pytest.mark.parametrize(
    "sig, code, line",
    [
        (signal.SIGINT, 130, "vddo: interrupted (nothing written)"),
        (signal.SIGTERM, 143, "vddo: stopped by SIGTERM (nothing written)"),
    ],
)
def test_a_signal_an_import_turns_into_its_own_error_is_still_one_line(
    tmp_path, monkeypatch, capsys, sig, code, line
):
    """A signal landing while C code initialises an extension module comes out as that
    module's ImportError (NumPy: "PyCapsule_Import could not import module 'datetime'",
    contourpy: "initialization failed"; seen 7 times in 80 interrupted starts under load).
    Here a real signal, and an import that does what such C code does with its exception."""
    (tmp_path / "vddo_ext_under_test.py").write_text(
        "import os, signal, time\n"
        "try:\n"
        f"    os.kill(os.getpid(), {int(sig)})\n"
        "    time.sleep(5)\n"
        "except BaseException:\n"
        "    raise ImportError('initialization failed') from None\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    from vddo.cli import commands, main

    monkeypatch.setattr(commands, "cmd_list", lambda a: __import__("vddo_ext_under_test"))
    assert main(["list"]) == code
    assert capsys.readouterr().err.splitlines() == [line]
