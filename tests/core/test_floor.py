"""Issue 22's speed part: the C++ floor of a tick (``_core.floor_tick``) and the bench's hanging
chain, whose many held joints exercise the loop's factor-based task algebra (Λ_x, J^{+M} only
applied through the factors of M and J M⁻¹ Jᵀ), against the Python loop (the reference)."""

import time

import numpy as np
import pytest

from vddo.core import core

pytestmark = [
    pytest.mark.core,
    pytest.mark.skipif(core is None, reason="the compiled core is not built"),
]


def test_floor_tick_is_seconds_per_tick_and_checks_its_inputs(robots, rng):
    """The median per tick of `rounds` rounds: half the rounds at least took that long, so
    t · reps · (rounds // 2 + 1) cannot exceed the wall time of the call (a total, or a time in
    another unit, would); wrong shapes and frame ids are refused."""
    r = robots["panda"]
    K = 5
    Q = np.array([r.random_state(rng)[0] for _ in range(K)])
    V = 0.3 * rng.standard_normal((K, r.nv))
    TAU = rng.standard_normal((K, r.nv))
    frames = [r.frame_id(r.ee_frame)]
    reps, rounds = 300, 3
    t0 = time.perf_counter()
    t = core.floor_tick(r.model, Q, V, TAU, frames, reps, rounds)
    wall = time.perf_counter() - t0
    assert 0 < t and t * reps * (rounds // 2 + 1) <= wall
    t0 = time.perf_counter()
    t = core.floor_tick(r.model, Q, V, TAU, frames, reps, rounds, True)  # the loop's own calls
    assert 0 < t and t * reps * (rounds // 2 + 1) <= time.perf_counter() - t0
    assert core.floor_tick(r.model, Q, V, TAU, [], 10, 1) > 0  # no frame: no Jacobians
    with pytest.raises(ValueError, match="K × nq"):
        core.floor_tick(r.model, Q[:, :-1], V, TAU, frames, 10)
    with pytest.raises(ValueError, match="K × nq"):
        core.floor_tick(r.model, Q, V[:-1], TAU, frames, 10)
    with pytest.raises(ValueError, match="frame id"):
        core.floor_tick(r.model, Q, V, TAU, [r.model.nframes], 10)
    with pytest.raises(ValueError, match="reps"):
        core.floor_tick(r.model, Q, V, TAU, frames, 0)


@pytest.mark.parametrize("links", [6, 14])
def test_hanging_chain_compiled_equals_python(links):
    """The bench's chain scenario (j2 … jn held, a spiric orbit on j1), off the submanifold, on
    both loops: states, torques and logs (V_x from the factors, ẋᵀΛ_xẋ = |L₀⁻¹ẋ|²) agree to
    1e-9; 6 links take the small-matrix products, 14 the rank updates."""
    from vddo.cli.bench_floor import chain_scenario
    from vddo.sim.simulator import Simulator

    sc = chain_scenario(links)
    sim = sc.simulator
    q0 = sc.q0.copy()
    q0[1:] = 0.05 * np.cos(np.arange(1, links))  # off the submanifold
    runs = {}
    for loop in ("auto", "python"):
        s = Simulator(sim.plant, sim.controller, sim.dt, loop=loop)
        runs[loop] = s.run(q0, sc.v0, 0.15)
    a, b = runs["auto"], runs["python"]
    assert a.meta["loop"] == "compiled" and b.meta["loop"] == "python"
    for what, x, y in [("q", a.q, b.q), ("v", a.v, b.v), ("tau", a.tau, b.tau)] + [
        (f"log {k}", a.logs[k], b.logs[k]) for k in b.logs
    ]:
        scale = max(1.0, float(np.nanmax(np.abs(y))))
        assert float(np.nanmax(np.abs(x - y))) / scale <= 1e-9, what
    assert np.ptp(a.logs["V_x"]) > 0  # the held joints moved: V_x is not trivially constant


@pytest.mark.slow
def test_bench_floor_group_reports_the_three_ratios(capsys):
    """`vddo bench --only floor` prints the loop tick over the C++ floor for the two examples and
    the 60-link chain, each with its budget (≤ 1, ≤ 1, ≤ 1.5), and over the floor of the loop's
    own Pinocchio calls."""
    from vddo.cli.commands import main

    assert main(["bench", "--quick", "--only", "floor"]) == 0
    out = capsys.readouterr().out
    for key, bound in (("planar", 1), ("panda", 1), ("chain60", 1.5)):
        line = next(s for s in out.splitlines() if s.startswith(f"loop_tick_over_cpp_floor_{key}"))
        assert f"budget ≤ {bound:g}" in line
        # the loop makes every call of its calls' floor and more: it cannot take much less
        own = next(s for s in out.splitlines() if s.startswith(f"loop_tick_over_loop_calls_{key}"))
        assert float(own.split()[1]) > 0.9, own
        assert any(s.startswith(f"loop_calls_over_cpp_floor_{key}") for s in out.splitlines())
