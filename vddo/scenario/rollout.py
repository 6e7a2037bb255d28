"""Many runs of one scenario at once (:func:`vddo.rollout`): N starts, and per-run values of the
keys that leave its structure alone (gains, orbit and law parameters, t_final), on threads.

The compiled loop releases the GIL while it runs (:mod:`vddo.sim.compiled`), so runs on threads
proceed in parallel. Every run is :meth:`Simulator.run` of a simulator no other thread touches
meanwhile: the scenario's own, or a copy built from its parsed TOML (:attr:`Scenario.raw`) with the
run's overrides applied — for each set of overrides at most one copy per thread, built when a
thread first needs it and handed on to the set's next run (a run resets its controller and plant;
the core's ``ClosedLoop`` and its Pinocchio data are made afresh for every run). So each trajectory
is its single run's, bit for bit. A loop in Python (a part not built into the core) holds the GIL:
such a batch runs on one thread.
"""

from __future__ import annotations

import copy
import json
import os
import threading
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from vddo.exceptions import ConfigError, DivergenceError, ScenarioError, VddoError
from vddo.model import Robot
from vddo.scenario import keypaths
from vddo.scenario.build import _simulation, build
from vddo.scenario.scenario import Scenario
from vddo.scenario.table import Table, check_document
from vddo.sim import compiled
from vddo.sim.simulator import Simulator
from vddo.sim.stability import Analysis
from vddo.sim.trajectory import Trajectory

T_FINAL = "simulation.t_final"  # a run's length: the simulator's argument, nothing to rebuild
_WHAT = "rollout overrides"


def rollout(
    scenario: Scenario,
    q0s: Any,
    v0s: Any = None,
    *,
    threads: int | None = None,
    overrides: Mapping[str, Any] | None = None,
    t_final: float | None = None,
) -> list[Trajectory]:
    """Run ``scenario`` from N starts at once, on ``threads`` threads (default: one per core).

    Run i starts at ``q0s[i]`` (shape (N, nq)) with velocity ``v0s[i]`` (shape (N, nv); None: at
    rest, as :meth:`Simulator.run` takes it) and lasts ``t_final`` seconds (default: the
    scenario's). ``overrides`` maps key paths of the scenario file (those of ``vddo sweep
    --vary``: ``law.K_omega``, ``orbit.alpha_theta``, ``constraint_controller.omega_x``,
    ``simulation.t_final``) to one value for every run, or to a sequence of N values, one per run
    (a key whose value is itself an array takes one array, or N arrays). Each trajectory equals,
    bit for bit, the single :meth:`Simulator.run` of the scenario built with that run's values,
    from that start.

    Runs without overrides use the scenario's own simulator and, on further threads, copies
    built from the scenario's TOML: changes made to its Python objects after loading reach only
    the runs on its own simulator (``threads=1`` runs them all there).

    Raises:
        ConfigError: ``q0s``/``v0s`` of the wrong shape or not finite (``key``, ``value``,
            ``choices``: the shape needed), an unknown key path (``key``, ``choices``: the keys
            there), ``threads`` < 1, overrides on a scenario not built from TOML.
        ScenarioError: a set of overrides that does not build (as :func:`vddo.load_scenario`
            says it; field ``run``: the first run with those values).
        DivergenceError: a run diverged (``run``: its index, ``trajectory``: its part so far);
            the other runs stop at their next start.
    """
    out = run_batch(
        scenario, q0s, v0s, threads=threads, overrides=overrides, t_final=t_final, fail_fast=True
    )
    for res in out:
        if isinstance(res, BaseException):
            raise res
    return out


def run_batch(
    source: Scenario | Simulator,
    q0s: Any,
    v0s: Any = None,
    *,
    threads: int | None = None,
    overrides: Mapping[str, Any] | None = None,
    t_final: float | None = None,
    analysis: Analysis | None = None,
    fail_fast: bool = False,
    keep: Callable[[Trajectory], Any] | None = None,
) -> list[Any]:
    """:func:`rollout`'s runs, each a Trajectory (or ``keep(trajectory)``, taken as the run
    ends: what a batch keeps of each run) or the exception it raised (field ``run``), in order.
    ``source`` may be a bare Simulator (no copies: one thread); ``analysis`` fixes every run's
    substeps (:meth:`Simulator.run`); ``fail_fast``: the runs not yet begun when one fails are
    not run (their entries are None)."""
    sc = source if isinstance(source, Scenario) else None
    sim = source.simulator if isinstance(source, Scenario) else source
    robot = sim.plant.robot
    Q0 = _starts(q0s, "q0s", robot.nq, None)
    N = len(Q0)
    V0 = np.zeros((N, robot.nv)) if v0s is None else _starts(v0s, "v0s", robot.nv, N)
    keys, raws, lengths = _overrides(sc, sim, overrides, N, t_final)
    n_threads = _threads(threads, N)
    if sc is None or not sc.raw or sim.loop == "python" or compiled.plan(sim)[0] is None:
        n_threads = 1  # nothing to copy, or a Python loop that holds the GIL: one thread
    pool = _Copies(sc, sim, raws)
    stop = threading.Event()
    out: list[Any] = [None] * N

    def one(i: int) -> None:
        if stop.is_set():
            return
        key = keys[i]
        try:
            got = pool.take(key)
        except Exception as e:  # the set's build failed: each of its runs says why
            out[i] = _mark(e, i)
            if fail_fast:
                stop.set()
            return
        s, owner = got
        try:
            tr = s.run(Q0[i], V0[i], lengths[i], analysis=analysis)
            if owner is not None:
                owner._tag(tr)
            if key:
                tr.meta["rollout"] = {"run": i, "overrides": dict(json.loads(key))}
            out[i] = tr if keep is None else keep(tr)
        except Exception as e:  # a run's own failure is its entry; the others go on
            if isinstance(e, DivergenceError) and e.trajectory is not None and owner is not None:
                owner._tag(e.trajectory)
            out[i] = _mark(e, i)
            if fail_fast:
                stop.set()
        finally:
            pool.give(key, got)

    first = {k: i for i, k in reversed(list(enumerate(keys)))}
    order = sorted(range(N), key=lambda i: (first[keys[i]], i))  # a set's runs one after another
    if n_threads == 1:
        for i in order:
            one(i)
    else:
        with ThreadPoolExecutor(n_threads, thread_name_prefix="vddo-rollout") as ex:
            list(ex.map(one, order))
    return out


class _Copies:
    """The simulators of each override set (by key), each in use by one thread at a time: the
    scenario's own for the set without overrides, and copies built from its TOML on demand."""

    def __init__(self, sc: Scenario | None, sim: Simulator, raws: dict[str, dict | None]):
        self._sc, self._raws = sc, raws
        self._free: dict[str, list[tuple[Simulator, Scenario | None]]] = {k: [] for k in raws}
        if "" in raws:
            self._free[""].append((sim, sc))
        self._failed: dict[str, BaseException] = {}
        self._lock = threading.Lock()

    def take(self, key: str) -> tuple[Simulator, Scenario | None]:
        with self._lock:
            if key in self._failed:  # a set that does not build is not built again
                raise copy.copy(self._failed[key])
            if self._free[key]:
                return self._free[key].pop()
        try:
            return self._build(key)  # outside the lock: another thread may build meanwhile
        except Exception as e:
            with self._lock:
                self._failed[key] = e
            raise

    def give(self, key: str, got: tuple[Simulator, Scenario | None]) -> None:
        with self._lock:
            self._free[key].append(got)

    def _build(self, key: str) -> tuple[Simulator, Scenario | None]:
        base = self._sc
        assert base is not None  # a bare simulator has no set to build (one thread, no key)
        raw = self._raws[key]
        try:
            sc = build(copy.deepcopy(base.raw if raw is None else raw), base.file)
        except ScenarioError:
            raise
        except VddoError as e:  # as the loader says it: the file named
            msg = f"{base.file}: {' '.join(str(e).split())}"
            raise ScenarioError(msg, file=base.file) from None
        sc.text, sc.overrides = base.text, base.overrides
        sc.simulator.loop = base.simulator.loop
        return sc.simulator, sc


def _mark(e: BaseException, i: int) -> BaseException:
    try:
        e.run = i  # type: ignore[attr-defined]
    except AttributeError:  # an exception type without a __dict__
        pass
    return e


def _threads(threads: int | None, N: int) -> int:
    if threads is None:
        threads = os.cpu_count() or 1
    if isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 1:
        raise ConfigError(
            f"threads must be an integer ≥ 1, got {threads!r}", key="threads", value=threads
        )
    return max(1, min(int(threads), N))


def _starts(x: Any, name: str, width: int, N: int | None) -> np.ndarray:
    """``x`` as an (N, width) array of finite floats, or a ConfigError naming the shape."""
    need = f"(N, {width})" if N is None else f"({N}, {width})"
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{name} must be an array of shape {need} of numbers", key=name, choices=need
        ) from None
    if a.ndim != 2 or a.shape[1] != width or a.shape[0] < 1 or (N is not None and a.shape[0] != N):
        raise ConfigError(
            f"{name} has shape {a.shape}; needs {need}: one row per run, {width} entries per row",
            key=name,
            value=a.shape,
            choices=need,
        )
    bad = np.nonzero(~np.isfinite(a).all(axis=1))[0]
    if len(bad):
        i = int(bad[0])
        raise ConfigError(f"{name}[{i}] is not finite: {a[i]}", key=f"{name}[{i}]", value=a[i])
    return a


def _plain(x: Any) -> Any:
    """A value as TOML reads it: NumPy scalars and arrays as Python numbers and lists."""
    if isinstance(x, np.ndarray | np.generic):
        return x.tolist()
    if isinstance(x, list | tuple):
        return [_plain(y) for y in x]
    if isinstance(x, dict):
        return {k: _plain(y) for k, y in x.items()}
    return x


def per_run(value: Any, current: Any, N: int) -> list | None:
    """The N values of a per-run override, or None where ``value`` is one value for all runs:
    a sequence of N values (of N arrays where the key's value in the file is an array)."""
    value = _plain(value)
    if not isinstance(value, list) or len(value) != N:
        return None
    if isinstance(current, list) and not all(isinstance(x, list) for x in value):
        return None  # one array for every run
    return value


def _overrides(
    sc: Scenario | None,
    sim: Simulator,
    overrides: Mapping[str, Any] | None,
    N: int,
    t_final: float | None,
) -> tuple[list[str], dict[str, dict | None], list[Any]]:
    """(per-run key of its override set, the raw document of each set's key, run lengths)."""
    items = dict(overrides or {})
    if items and (sc is None or not sc.raw):
        raise ConfigError(
            "overrides need a scenario loaded from TOML (vddo.load_scenario): they are key "
            "paths of its file",
            key="overrides",
        )
    if T_FINAL in items and t_final is not None:
        raise ConfigError(
            f"give t_final or the override {T_FINAL!r}, not both", key=T_FINAL, value=t_final
        )
    vals: dict[str, list] = {}
    for path in sorted(items):
        keypaths.parse_path(path, _WHAT)
        current = keypaths.lookup(sc.raw, path, _WHAT) if sc is not None else None
        many = per_run(items[path], current, N)
        vals[path] = many if many is not None else [_plain(items[path])] * N
    default = t_final if t_final is not None else (sc.t_final if sc is not None else None)
    lengths = vals.pop(T_FINAL, None) or [default] * N
    if any(t is None for t in lengths):
        raise ConfigError("t_final: give the runs' length [s]", key="t_final")
    for t in {repr(t): t for t in lengths}.values():
        try:
            sim.ticks(t)  # not a positive number, shorter than dt, or too long
        except ConfigError as e:
            raise ConfigError(str(e), key="t_final", value=t) from None
    try:
        keys = [json.dumps([[p, vals[p][i]] for p in vals], allow_nan=False) for i in range(N)]
    except (TypeError, ValueError) as e:
        raise ConfigError(
            f"{_WHAT}: values must be numbers, strings, booleans, arrays or tables ({e})",
            key="overrides",
        ) from None
    if not vals:
        keys = [""] * N
    raws: dict[str, dict | None] = {}
    for i, key in enumerate(keys):
        if key in raws:
            continue
        if not key:
            raws[key] = None  # the scenario itself
            continue
        raw = copy.deepcopy(sc.raw)  # type: ignore[union-attr]
        for p, v in json.loads(key):
            try:
                keypaths.apply(raw, p, v, _WHAT)
            except ConfigError as e:
                e.run = i  # type: ignore[attr-defined]
                raise
        raws[key] = raw
    return keys, raws, lengths


def is_start_key(path: str) -> bool:
    """Whether a key path sets the run's start: ``simulation.q0``, ``simulation.v0[1]`` …"""
    keys = keypaths.parse_path(path)
    return len(keys) >= 2 and keys[0] == "simulation" and keys[1] in ("q0", "v0")


def start_only(raw: dict) -> bool:
    """Whether building ``raw`` reads [simulation] q0 and v0 only as the run's start, so that
    scenarios differing in them alone are one build and many starts: per-joint orbits
    ([[joint_orbit]]) with q0 or v0 given. (A task controller's automatic gains are Λ_x at the
    projected start, and without a given start the per-joint orbits move it onto the orbits.)"""
    st = raw.get("simulation")
    given = isinstance(st, dict) and ("q0" in st or "v0" in st)
    return given and "joint_orbit" in raw and "constraint" not in raw and "nullspace" not in raw


def start_of(raw: dict, file: str, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(q0, v0) of ``raw``'s [simulation] table as its build reads them, and with its errors
    (ScenarioError): with :func:`start_only`, a build of the same document but for its start
    plus these make the scenario of ``raw``."""
    check_document(raw, file)
    s = _simulation(Table(raw, "", file).table("simulation"), robot)
    return s.q0, s.v0
