"""The Python package against the Rust library: the same optimum as the
`recede` program, closed loops that reach the ball (simulated, and driven
from a Python loop with a numpy plant), the checker's verdicts, errors for
bad input, and solves that release the GIL."""

import json
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import recede

# The examples' numpy plant, so that the tests drive the same one.
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "examples"))
from plant import distance, rk4  # noqa: E402

X0 = [1.0, 1.0, 0.0]


def recede_program():
    """The `recede` binary built from the same commit (set by `cargo xtask
    test`), or None."""
    path = os.environ.get("RECEDE_BIN")
    return path if path and os.path.exists(path) else None



@pytest.mark.parametrize("solver", ["ipopt", "sqp"])
def test_the_paper_ocp_from_1_1_0_equals_the_rust_result(solver):
    program = recede_program()
    if program is None:
        if os.environ.get("RECEDE_REQUIRE_BIN"):
            pytest.fail("RECEDE_BIN does not name the recede program")
        pytest.skip("RECEDE_BIN not set: no recede program to compare with")
    ocp = recede.Ocp("unicycle", design="paper", intervals=20)
    sol = ocp.solve(X0, solver=solver)
    out = subprocess.run(
        [program, "solve", "--model", "unicycle", "--design", "paper", "--x0", "1,1,0",
         "--solver", solver, "--json"],
        check=True, capture_output=True, text=True,
    )
    rust = json.loads(out.stdout)
    assert sol["success"] and rust["status"] == sol["status"]
    assert sol["branch"] == rust["branch"]
    assert sol["iterations"] == rust["iterations"]
    # The same code on the same data: equal to rounding.
    assert sol["value"] == pytest.approx(rust["value"], rel=1e-12)
    np.testing.assert_allclose(sol["states"], np.array(rust["states"]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(sol["controls"], np.array(rust["controls"]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(sol["times"], np.array(rust["times"]), rtol=0, atol=1e-15)
    assert sol["states"].shape == (21, 3) and sol["controls"].shape == (20, 2)
    np.testing.assert_array_equal(sol["states"][0], X0)


def test_a_simulated_closed_loop_reaches_the_ball_and_writes_the_cli_json():
    ocp = recede.Ocp("unicycle", intervals=20)
    run = recede.simulate(ocp, X0, solver="sqp", budget=0.0, stop_radius=0.05)
    assert run["time_to_ball"] is not None and run["time_to_ball"] <= 8.0
    assert run["fallbacks"] == 0
    assert run["final_norm"] <= 0.05
    n = len(run["t"])
    assert run["states"].shape == (n, 3) and run["controls"].shape == (n, 2)
    # The value falls along the loop (Theorem 1's Lyapunov function).
    values = run["values"][~np.isnan(run["values"])]
    assert values[-1] < 0.1 * values[0]
    doc = json.loads(run["json"])
    assert doc["status"] == "complete"
    assert doc["scenario"]["model"] == "unicycle" and doc["scenario"]["solver"] == "sqp"
    assert len(doc["run"]["steps"]) == n
    assert doc["run"]["steps"][0]["state"] == X0


def test_the_controller_drives_a_python_plant_into_the_ball():
    ocp = recede.Ocp("unicycle", intervals=20)
    ctrl = recede.Controller(ocp, solver="sqp", budget=0.0)
    assert ctrl.delta == pytest.approx(0.1) and ctrl.solver == "sqp"
    x, t = np.array(X0), 0.0
    sources = []
    while t < 8.0 and distance(x) > 0.05:
        step = ctrl.step(t, x)
        sources.append(step["source"])
        assert sum(d for d, _ in step["segments"]) == pytest.approx(ctrl.delta)
        for duration, u in step["segments"]:
            for _ in range(4):
                x = rk4(x, u, duration / 4)
        t += ctrl.delta
    assert distance(x) <= 0.05, f"at t = {t}: {x}"
    assert sources[0] == "solved"
    assert not any(s.startswith("fallback") for s in sources), sources
    rec = step["record"]
    assert rec["step"] == len(sources) - 1 and rec["value"] is not None
    ctrl.reset()
    again = ctrl.step(0.0, np.array(X0))
    assert again["record"]["step"] == 0


def test_a_two_phase_real_time_iteration_drives_a_python_plant_into_the_ball():
    """`prepare()` while the plant moves, then each step is one QP from the
    measured state (the plant's RK4, not the controller's prediction)."""
    ocp = recede.Ocp("unicycle", design="quadratic", intervals=20)
    ctrl = recede.Controller(
        ocp, solver="sqp", budget=0.0, iterations_per_step=1, prepared_feedback=True
    )
    x, t = np.array([2.0, -1.0, np.pi]), 0.0
    records = []
    while t < 8.0 and distance(x) > 0.05:
        step = ctrl.step(t, x)
        records.append(step["record"])
        for duration, u in step["segments"]:
            for _ in range(4):
                x = rk4(x, u, duration / 4)
        prepared = ctrl.prepare()
        assert prepared is None or prepared > 0.0
        t += ctrl.delta
    assert distance(x) <= 0.05, f"at t = {t}: {x}"
    assert records[0]["preparation_ms"] is None
    warm = [r for r in records[1:] if r["status"] is not None]
    assert len(warm) >= 20
    assert all(r["preparation_ms"] is not None and r["iterations"] == 1 for r in warm)
    assert not any(r["source"].startswith("fallback") for r in records)


def test_the_checker_says_what_the_paper_report_says():
    paper = recede.check(recede.Ocp("unicycle", design="paper"))
    verdicts = {c["condition"]: c["holds"] for c in paper["conditions"]}
    assert verdicts["SC2"] is False and verdicts["SC3"] is False
    assert paper["all_hold"] is False
    full = recede.check(recede.Ocp("unicycle", design="full-state"))
    assert full["all_hold"] is True and len(full["conditions"]) >= 3
    car = recede.check(recede.Ocp("car", design="paper"))
    assert car["all_hold"] is True


def test_bad_input_raises_naming_the_argument_and_value():
    with pytest.raises(ValueError, match=r"model = \"boat\""):
        recede.Ocp("boat")
    with pytest.raises(ValueError, match="intervals = 0"):
        recede.Ocp(intervals=0)
    with pytest.raises(ValueError, match="design"):
        recede.Ocp("car", design="full-state")
    with pytest.raises(TypeError):
        recede.Ocp(intervals="twenty")
    ocp = recede.Ocp()
    with pytest.raises(ValueError, match="x0"):
        ocp.solve([1.0, 1.0])
    with pytest.raises(ValueError, match="x0"):
        ocp.solve([float("nan"), 1.0, 0.0])
    with pytest.raises(TypeError):
        ocp.solve("1,1,0")
    with pytest.raises(ValueError, match=r"solver = \"nope\".*ipopt"):
        ocp.solve(X0, solver="nope")
    with pytest.raises(ValueError, match="transcription"):
        ocp.solve(X0, transcription="shooting-star")
    with pytest.raises(ValueError, match="t0"):
        ocp.solve(X0, t0=float("inf"))
    with pytest.raises(ValueError, match="delta"):
        recede.Controller(ocp, delta=-0.1)
    with pytest.raises(ValueError, match="budget"):
        recede.simulate(ocp, X0, budget=-1.0)
    ctrl = recede.Controller(ocp, solver="sqp")
    with pytest.raises(ValueError, match="3 components"):
        ctrl.step(0.0, [1.0, 1.0])
    with pytest.raises(ValueError):
        ctrl.step(0.0, [1.0, float("inf"), 0.0])
    with pytest.raises(ValueError, match="terminal parameters"):
        recede.check(recede.Ocp("car"))
    assert issubclass(recede.SolveError, RuntimeError)


def test_solver_names_are_the_backends_compiled_in():
    names = recede.solver_names()
    assert {"ipopt", "sqp", "sqp-riccati", "argmin-lbfgs"} <= set(names)


def test_a_closed_loop_releases_the_gil():
    """While a loop runs in a thread, the main thread keeps running Python:
    were the GIL held, it would stand still for the whole call."""
    ocp = recede.Ocp("unicycle", intervals=20)
    span = {}

    def work():
        span["start"] = time.perf_counter()
        recede.simulate(ocp, X0, solver="ipopt", budget=0.0, duration=1.0)
        span["end"] = time.perf_counter()

    worker = threading.Thread(target=work)
    stamps = []
    worker.start()
    while worker.is_alive():
        stamps.append(time.perf_counter())
    worker.join()
    inside = [s for s in stamps if span["start"] <= s <= span["end"]]
    length = span["end"] - span["start"]
    assert length > 0.05, "the loop was too short to tell"
    edges = [span["start"]] + inside + [span["end"]]
    longest_gap = max(b - a for a, b in zip(edges, edges[1:]))
    assert longest_gap < 0.5 * length, f"main thread stood still {longest_gap:.3f} s of {length:.3f} s"


def test_a_refused_real_time_iterate_is_retried_unless_turned_off():
    """From (1, 1, 0) one prepared iteration's step is sometimes refused;
    the retry within the step (the default) leaves no fallback."""
    ocp = recede.Ocp("unicycle", design="quadratic", intervals=20)
    common = dict(
        solver="sqp",
        budget=0.0,
        duration=8.0,
        stop_radius=0.05,
        iterations_per_step=1,
        prepared_feedback=True,
    )
    retried = recede.simulate(ocp, [1.0, 1.0, 0.0], **common)
    plain = recede.simulate(ocp, [1.0, 1.0, 0.0], retry_refused_iterate=False, **common)
    assert retried["time_to_ball"] is not None
    assert retried["fallbacks"] == 0
    assert plain["fallbacks"] > 0
