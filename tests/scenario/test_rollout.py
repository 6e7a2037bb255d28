"""Issue 24: vddo.rollout — many starts and per-run values of one scenario on threads, each run
bit for bit its single Simulator.run (compiled loop and Python loop), and bad input refused with
the repository's exceptions and their fields."""

import copy

import numpy as np
import pytest

import vddo
from vddo.exceptions import ConfigError, ScenarioError
from vddo.scenario.build import build
from vddo.scenario.keypaths import apply
from vddo.scenario.rollout import per_run, rollout, start_of, start_only


def _same(a, b):
    """Bit for bit: time, state, torque, every log (NaN where the law did not log), checks."""
    for f in ("t", "q", "v", "tau", "step_errors"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert a.logs.keys() == b.logs.keys()
    for k in a.logs:
        assert np.array_equal(a.logs[k], b.logs[k], equal_nan=True), k
    assert a.incomputable_ticks == b.incomputable_ticks
    assert a.meta["loop"] == b.meta["loop"]


def _starts(sc, n, rng, spread=0.1):
    return sc.q0 + spread * rng.standard_normal((n, sc.robot.nq)), 0.2 * rng.standard_normal(
        (n, sc.robot.nv)
    )


@pytest.mark.core
def test_compiled_runs_on_two_threads_equal_their_single_runs(rng):
    sc = vddo.load_scenario(None)
    Q, V = _starts(sc, 5, rng)
    trs = vddo.rollout(sc, Q, V, threads=2, t_final=0.4)
    assert len(trs) == 5
    for i, tr in enumerate(trs):
        ref = sc.simulator.run(Q[i], V[i], 0.4)
        assert ref.meta["loop"] == "compiled"
        _same(tr, ref)
        assert tr.meta["scenario"] == sc.name and tr.meta["scenario_text"] == sc.text
    # no v0s: at rest, as Simulator.run takes v0 = None
    (tr,) = vddo.rollout(sc, Q[:1], threads=2, t_final=0.2)
    _same(tr, sc.simulator.run(Q[0], None, 0.2))


def _built(sc, values):
    raw = copy.deepcopy(sc.raw)
    for p, v in values.items():
        apply(raw, p, v)
    return build(raw, sc.file)


@pytest.mark.core
def test_overrides_one_value_and_per_run_equal_the_scenario_built_with_them(rng):
    sc = vddo.load_scenario(None)
    Q, V = _starts(sc, 4, rng)
    K = [60.0, 100.0, 140.0, 180.0]
    T = [0.3, 0.4, 0.3, 0.25]
    over = {
        "law.K_omega": K,  # per run
        "orbit.alpha_theta": 2.2,  # one value
        "constraint_controller.K_x": [16.0, 20.0],  # one array (a scalar in the file) for all
        "simulation.t_final": T,  # per run: the run's length, no rebuild
    }
    trs = vddo.rollout(sc, Q, V, threads=2, overrides=over)
    for i, tr in enumerate(trs):
        one = _built(
            sc,
            {
                "law.K_omega": K[i],
                "orbit.alpha_theta": 2.2,
                "constraint_controller.K_x": [16.0, 20.0],
            },
        )
        ref = one.simulator.run(Q[i], V[i], T[i])
        _same(tr, ref)
        assert tr.meta["rollout"]["overrides"]["law.K_omega"] == K[i]
    # the values did something: a run with other values is another run
    assert not np.array_equal(trs[0].q[-1], vddo.rollout(sc, Q[:1], V[:1], t_final=0.3)[0].q[-1])


def test_python_loop_runs_equal_their_single_runs(rng):
    """A scenario on the Python loop (the reference; the batch then runs on one thread), with
    per-run overrides: the copies it builds run on the Python loop too."""
    sc = vddo.load_scenario("docs/basin_1dof.toml")
    sc.simulator.loop = "python"
    Q = np.array([[0.3], [-0.5], [1.0]])
    V = np.array([[0.0], [2.0], [-1.0]])
    trs = rollout(sc, Q, V, threads=2, t_final=0.2)
    for i, tr in enumerate(trs):
        assert tr.meta["loop"] == "python"
        _same(tr, sc.simulator.run(Q[i], V[i], 0.2))
    K = [150.0, 200.0, 250.0]
    trs = rollout(sc, Q, V, threads=2, t_final=0.2, overrides={"joint_orbit[0].law.K_omega": K})
    for i, tr in enumerate(trs):
        one = _built(sc, {"joint_orbit[0].law.K_omega": K[i]})
        one.simulator.loop = "python"
        _same(tr, one.simulator.run(Q[i], V[i], 0.2))


def test_per_run_or_one_value():
    assert per_run([1.0, 2.0, 3.0], 5.0, 3) == [1.0, 2.0, 3.0]
    assert per_run(np.array([1.0, 2.0, 3.0]), 5.0, 3) == [1.0, 2.0, 3.0]
    assert per_run([1.0, 2.0], 5.0, 3) is None  # not N values: one value (an array) for all
    assert per_run([0.1, 0.2, 0.3], [0.0, 0.0, 0.0], 3) is None  # the key is an array: one
    assert per_run([[0.1], [0.2], [0.3]], [0.0], 3) == [[0.1], [0.2], [0.3]]
    assert per_run("stop", "hold", 4) is None
    assert per_run([{"type": "zda"}, {"type": "vddo"}], {"type": "zda"}, 2) == [
        {"type": "zda"},
        {"type": "vddo"},
    ]


@pytest.fixture(scope="module")
def default():
    return vddo.load_scenario(None)


@pytest.mark.parametrize(
    "q0s, key",
    [
        (np.zeros((2, 4)), "q0s"),  # nq = 3
        (np.zeros(3), "q0s"),  # one start, not (N, nq)
        (np.zeros((0, 3)), "q0s"),
        ([["a", 1, 2]], "q0s"),
        (np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]), "q0s[1]"),
    ],
)
def test_bad_starts_are_config_errors_with_the_key(default, q0s, key):
    with pytest.raises(ConfigError) as e:
        rollout(default, q0s, t_final=0.1)
    assert e.value.key == key
    if key == "q0s":
        assert e.value.choices == "(N, 3)"


def test_bad_velocities_threads_and_lengths(default):
    Q = np.zeros((2, 3))
    with pytest.raises(ConfigError) as e:
        rollout(default, Q, np.zeros((3, 3)), t_final=0.1)
    assert e.value.key == "v0s" and e.value.choices == "(2, 3)" and e.value.value == (3, 3)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ConfigError) as e:
            rollout(default, Q, threads=bad, t_final=0.1)
        assert e.value.key == "threads"
    with pytest.raises(ConfigError) as e:
        rollout(default, Q, t_final=0.1, overrides={"simulation.t_final": 0.2})
    assert e.value.key == "simulation.t_final"
    with pytest.raises(ConfigError) as e:
        rollout(default, Q, overrides={"simulation.t_final": [0.2, -1.0]})
    assert e.value.key == "t_final" and e.value.value == -1.0


def test_unknown_keys_and_bad_values(default):
    Q = np.zeros((2, 3))
    with pytest.raises(ConfigError) as e:
        rollout(default, Q, t_final=0.1, overrides={"law.K_omegaa.x": 1.0})
    assert e.value.key == "law.K_omegaa.x" and "K_omega" in e.value.choices
    with pytest.raises(ConfigError) as e:
        rollout(default, Q, t_final=0.1, overrides={"constraint[5].target": 0.1})
    assert e.value.key == "constraint[5].target" and e.value.choices == [0, 1]
    with pytest.raises(ConfigError, match="key path") as e:
        rollout(default, Q, t_final=0.1, overrides={"law..K_omega": 1.0})
    # a value the build refuses: its scenario error, naming the key, and the run
    with pytest.raises(ScenarioError) as e:
        rollout(default, Q, t_final=0.1, overrides={"law.K_omega": [100.0, "fast"]})
    assert e.value.key == "law.K_omega" and e.value.run == 1


def test_starts_of_per_joint_orbits_are_their_builds():
    """start_of reads a document's start as its build does, and start_only says where that is
    the whole difference (per-joint orbits; not a task controller, whose gains are Λ_x at the
    projected start)."""
    sc = vddo.load_scenario("docs/basin_1dof.toml")
    raw = copy.deepcopy(sc.raw)
    apply(raw, "simulation.q0[0]", 0.7)
    apply(raw, "simulation.v0[0]", -3.0)
    q0, v0 = start_of(raw, sc.file, sc.robot)
    one = build(copy.deepcopy(raw), sc.file)
    assert np.array_equal(q0, one.q0) and np.array_equal(v0, one.v0)
    assert start_only(raw) and not start_only(vddo.load_scenario(None).raw)


def test_a_diverging_run_is_its_error_with_the_run_and_its_trajectory(default):
    Q = np.tile(default.q0, (2, 1))
    V = np.array([[0.0, 0.0, 0.0], [3e6, 0.0, 0.0]])  # 3e6 rad/s: past the divergence check
    with pytest.raises(vddo.DivergenceError) as e:
        rollout(default, Q, V, threads=1, t_final=0.1)
    assert e.value.run == 1 and e.value.trajectory is not None
    assert e.value.trajectory.meta["scenario"] == default.name
