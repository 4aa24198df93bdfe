"""The Monte-Carlo under model error (`c4drake.studies.monte_carlo`, `c4drake montecarlo`): the
draws, the drawn plant against the nominal controller, the runs on the recycling pool, the
command's one set of files and its one-line errors."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from c4drake.errors import InputError
from c4drake.scenario import load_scenario
from c4drake.studies import monte_carlo as mc
from c4drake.studies import executors
from c4drake.studies.executors import RecyclingProcessPool

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
#: The cascade on elastic cables, true state, a slow circle, 0.3 s after a 0.2 s ramp-in: cheap.
SHORT = ("{plant: {model: elastic}, estimator: {source: true_state}, allocator: {t_min: 100}, "
         "controller: {cascade: {setpoint_spacing: 0.01}}, trajectory: !CircleTrajectory "
         "{center: [0.0, 0.0, 3.0], radius: 15.0, period: 600.0, ramp_time: 0.2}}")


def _short():
    return load_scenario(DIAGRAMS / "realistic_circle_z3.yaml", SHORT, duration=0.5)


def test_draws_are_uniform_within_the_spread_and_reproducible():
    """Each column uniform on ±its half-width h about its centre (1 for the factors, 0 m for
    the CG offsets): within the range, both ends reached, mean 0 and standard deviation h / √3
    to five standard errors of N draws (h / √(3 N) and h / √(15 N) for a uniform); each end is
    missed by more than ε h with probability (1 − ε / 2)^N, 1e-9 at ε = 2 ln(1e9) / N."""
    spread = mc.ModelErrorSpread()
    n = 4000
    d = mc.draw_model_errors(n, 7, spread)
    assert np.array_equal(d, mc.draw_model_errors(n, 7, spread))
    end = 1.0 - 2.0 * np.log(1e9) / n
    for column, centre, half in ((0, 1.0, 0.10), (1, 1.0, 0.20), (2, 1.0, 0.20),
                                 (3, 0.0, 0.05), (4, 0.0, 0.05), (5, 0.0, 0.05)):
        x = d[:, column] - centre
        assert np.all(np.abs(x) <= half)
        assert x.max() > end * half and x.min() < -end * half     # the whole range is used
        assert abs(x.mean()) < 5.0 * half / np.sqrt(3.0 * n)
        assert abs(np.std(x) - half / np.sqrt(3.0)) < 5.0 * half / np.sqrt(15.0 * n)
    assert np.all(d[:, 6] == 1e-6)
    with pytest.raises(InputError, match="axial_stiffness"):
        mc.draw_model_errors(3, 0, mc.ModelErrorSpread(axial_stiffness=1.5))


def test_the_drawn_plant_changes_and_the_controller_keeps_the_nominal_model():
    s = _short()
    draw = np.array([1.05, 0.85, 1.1, 0.01, -0.02, 0.03, 2e-6])
    p = mc.perturbed(s, draw, seed=9)
    EA, J = s.controller.model.rope(s.plant)
    assert p.plant.mass == pytest.approx(1.05 * s.plant.mass, rel=1e-14)
    assert p.plant.cable.axial_stiffness() == pytest.approx(0.85 * EA, rel=1e-14)
    assert p.plant.cable.reel_inertia == pytest.approx(1.1 * J, rel=1e-14)
    assert p.plant.cg_offset == pytest.approx([0.01, -0.02, 0.03])
    assert p.plant.cable.weight() == pytest.approx(s.plant.cable.weight(), rel=1e-14)
    assert p.sensors.encoders.noise == 2e-6 and p.sensors.encoders.seed == 9
    mass, inertia, cg = p.controller.model.resolve(p.plant, p.geometry.ee_side)
    assert mass == pytest.approx(s.plant.mass) and np.allclose(cg, 0.0)
    assert p.controller.model.rope(p.plant) == pytest.approx((EA, J))


def test_model_error_moves_the_end_effector_and_the_runs_on_a_recycling_pool_all_return():
    """5 runs on one worker recycled every 2 tasks (3 pools): every result back, the same as
    in process, the workers' BLAS on one thread; the exact model's run (no spread) tracks to micrometres, the drawn ones not."""
    s = _short()
    pool = RecyclingProcessPool(1, tasks_per_worker=2)
    try:
        study = mc.monte_carlo(s, runs=5, seed=3, executor=pool)
        # each worker started with one BLAS thread (`executors.worker_start`)
        threads = pool.submit(executors.blas_threads).result()
    finally:
        pool.shutdown()
    assert pool.pools_started >= 3 and len(study.results) == 5
    assert threads == [1] * len(executors.blas_threads())
    again = mc.run_drawn(dataclasses.replace(s, simulator=None), _yaml(s), study.draws[2],
                         3 + 1 + 2)
    assert again["peak_error_tracking"] == study.results[2]["peak_error_tracking"]
    exact = mc.monte_carlo(s, runs=1, seed=3, executor=None,
                           spread=mc.ModelErrorSpread(0.0, 0.0, 0.0, 0.0, 0.0))
    assert exact.peak_errors()[0] < 3e-5                  # 11 µm measured
    assert study.peak_errors().min() > 10 * exact.peak_errors()[0]
    summary = study.summary()
    assert summary["runs"] == 5 and summary["failed_runs"] == 0
    assert summary["peak_error_tracking"]["p50"] <= summary["peak_error_tracking"]["p95"]


def _yaml(scenario):
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(scenario.simulator)


def test_command_writes_one_set_and_refuses_bad_arguments(tmp_path, capsys):
    from c4drake.cli import main

    out = tmp_path / "mc"
    assert main(["montecarlo", str(DIAGRAMS / "realistic_circle_z3.yaml"), "--set", SHORT,
                 "--duration", "0.5", "--runs", "2", "--workers", "1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary["files"]) == sorted(["runs.csv", "histogram.png", "summary.json"])
    assert sorted(p.name for p in out.iterdir()) == sorted(summary["files"])
    assert summary["runs"] == 2 and len((out / "runs.csv").read_text().splitlines()) == 3
    for bad, field in ((["--runs", "0"], "--runs"), (["--encoder-noise", "-1"], "--encoder-noise"),
                       (["--workers", "0"], "--workers")):
        assert main(["montecarlo", str(DIAGRAMS / "realistic_circle_z3.yaml"), "--set", SHORT,
                     "--out", str(tmp_path / "bad")] + bad) == 2
        assert field in capsys.readouterr().err


def _raises_in_run_1(scenario, simulator_yaml, draw, seed):
    """`run_drawn`, but run 1 of a study of seed 0 (its seed is 2) raises as the scheduled
    LQR's design did at a grid corner: a module-level function, so that a spawned worker
    unpickles it."""
    from c4drake.errors import SaturatedAllocation

    if seed == 2:
        raise SaturatedAllocation("TensionAllocator at ee_state [-24.0, 24.0, 3.0]: the "
                                  "allocation is saturated\nso it has no derivative")
    return mc.run_drawn(scenario, simulator_yaml, draw, seed)


def test_a_run_that_raises_is_a_failed_row_and_the_others_finish(tmp_path, monkeypatch,
                                                                 capsys):
    """3 runs of the command on its process pool (one spawned worker), run 1 raising: the
    study finishes, runs.csv holds run 1 with its cause (the message's first line) and no
    figures, summary.json counts it by cause, and the figures are those of runs 0 and 2."""
    import csv

    from c4drake.cli import main

    monkeypatch.setattr(mc, "run_drawn", _raises_in_run_1)
    out = tmp_path / "mc"
    assert main(["montecarlo", str(DIAGRAMS / "realistic_circle_z3.yaml"), "--set", SHORT,
                 "--duration", "0.5", "--runs", "3", "--workers", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert [row["run"] for row in rows] == ["0", "1", "2"]
    assert rows[1]["failure"] == ("SaturatedAllocation: TensionAllocator at ee_state "
                                  "[-24.0, 24.0, 3.0]: the allocation is saturated")
    assert rows[1]["peak_error_tracking"] == "nan" and rows[1]["partial"] == "1"
    assert rows[0]["failure"] == rows[2]["failure"] == ""
    ended = [float(rows[k]["peak_error_tracking"]) for k in (0, 2)]
    assert all(0.0 < e < 1e-2 for e in ended)                  # runs that tracked, to < 1 cm
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 3 and summary["failed_runs"] == 1
    assert summary["failure_causes"] == {"SaturatedAllocation": 1}
    assert summary["peak_error_tracking"]["max"] == pytest.approx(max(ended), rel=1e-9)
    assert summary["peak_error_tracking"]["p50"] == pytest.approx(np.mean(ended), rel=1e-9)
    assert "1 failed (SaturatedAllocation 1)" in printed and "run 1 failed: Saturated" in printed
    assert sorted(p.name for p in out.iterdir()) == sorted(summary["files"])


def test_a_run_that_stops_early_is_failed_with_its_stop_event():
    runs = mc.MonteCarlo(np.ones((2, 7)), [
        {"peak_error_tracking": 2e-3, "peak_error": 3e-3, "min_tension": 90.0,
         "max_tension": 400.0, "partial": False, "failure": "", "kind": ""},
        {"peak_error_tracking": np.inf, "peak_error": 0.5, "min_tension": 10.0,
         "max_tension": 9000.0, "partial": True, "kind": "integrator_failure",
         "failure": "integrator failure at t = 0.3 s: step size below the minimum"}], 1.0, 0)
    summary = runs.summary()
    assert summary["failed_runs"] == 1
    assert summary["failure_causes"] == {"integrator_failure": 1}
    assert summary["peak_error_tracking"]["max"] == 2e-3           # over the run that ended
    assert (summary["min_tension"], summary["max_tension"]) == (10.0, 9000.0)
    json.dumps(summary, allow_nan=False)                         # no NaN nor Infinity


def test_a_duration_inside_the_ramp_in_is_refused_before_any_run(tmp_path, monkeypatch,
                                                                 capsys):
    from c4drake.cli import main

    monkeypatch.setattr(mc, "run_drawn", lambda *a: pytest.fail("a run started"))
    out = tmp_path / "mc"
    assert main(["montecarlo", str(DIAGRAMS / "realistic_circle_z3.yaml"), "--runs", "4",
                 "--duration", "0.5", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "--duration = 0.5 s" in err and "ramp_time = 10 s" in err
    assert "realistic_circle_z3.yaml" in err and not out.exists()
    s = _short()                                                  # ramp-in 0.2 s, logs 0.01 s
    for duration in (0.1, 0.2, 0.205):
        with pytest.raises(InputError, match=r"duration = .* give at least 0\.21 s"):
            mc.monte_carlo(dataclasses.replace(s, duration=duration), runs=1)
    mc.check_outlasts_ramp_in(dataclasses.replace(s, duration=0.21))


def test_an_interruption_or_a_users_mistake_in_a_run_still_stops_the_study():
    """`recorded` turns a run's failure into its result, but not Ctrl-C or SIGTERM
    (KeyboardInterrupt, `io.Interrupted`) nor a user's mistake (InputError)."""
    from c4drake.io import Interrupted

    for error in (KeyboardInterrupt(), Interrupted("SIGTERM"), InputError("plant.mass = -1")):
        def task(error=error):
            raise error

        with pytest.raises(type(error)):
            executors.recorded(task)
    assert executors.recorded(divmod, 1, 0) == executors.Failed(
        "ZeroDivisionError", "ZeroDivisionError: integer division or modulo by zero")
    assert executors.recorded(divmod, 7, 2) == (3, 1)


def test_the_runs_plan_the_set_points_once_and_a_changed_input_plans_again():
    """The drawn runs keep the nominal controller, so their cascades share one plan of the path
    (`make_joint_reference`): the same set-points as planned afresh; a change of what the plan
    reads (the controller's mass, the path) plans again."""
    from c4drake.build import controllers
    from c4drake.scenario.resolve import resolve

    s = _short()
    draws = mc.draw_model_errors(2, 5, mc.ModelErrorSpread())
    first, second = (resolve(mc.perturbed(s, d, k)) for k, d in enumerate(draws))
    assert first.plant.mass != second.plant.mass
    planned = controllers.make_joint_reference(first)
    assert controllers.make_joint_reference(second) is planned
    fresh = controllers._plan_joint_reference(second, None)
    for name in ("times", "free_lengths", "tensions", "ok", "wrenches", "dashpots"):
        np.testing.assert_array_equal(getattr(planned, name), getattr(fresh, name))
    heavier = resolve(dataclasses.replace(s, controller=dataclasses.replace(
        s.controller, model=dataclasses.replace(s.controller.model, mass=1.01 * s.plant.mass))))
    other = controllers.make_joint_reference(heavier)
    assert other is not planned and not np.array_equal(other.tensions, planned.tensions)
    slower = load_scenario(DIAGRAMS / "realistic_circle_z3.yaml", SHORT.replace(
        "period: 600.0", "period: 700.0"), duration=0.5)
    assert not np.array_equal(controllers.make_joint_reference(slower).free_lengths,
                              planned.free_lengths)
