"""Every controller with the estimator on the plants with winches, the motors' torque and power,
the divergence stop, and the controllers' comparison (`c4drake.studies.comparison`,
`c4drake compare`): checked against independent computations (the straight elastic inverse, the
cables' kinematics, τ = r T) on short runs."""

import json
from pathlib import Path

import numpy as np
import pytest

from c4drake.build import STRAIGHT_ROPE_WEIGHT, controller_rope, make_allocator
from c4drake.cli import main
from c4drake.model.kinematics import sagging_forward_kinematics
from c4drake.model.wrench import required_wrench
from c4drake.scenario import load_scenario
from c4drake.run.simulation import simulate
from c4drake.studies import comparison
from c4drake.design.lqr_schedule import computed_torque_twin, design_twin

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
CIRCLE = DIAGRAMS / "realistic_circle_z3.yaml"


def _case(controller, plant, duration, **more):
    s = load_scenario(CIRCLE, text=comparison.case_overrides(controller, plant),
                      duration=duration)
    return simulate(s, **more)


def test_the_weightless_rope_is_the_straight_elastic_cable():
    """Forward kinematics with the estimator's rope for straight elastic cables against the
    independent inverse: lengths ℓ = L EA / (EA + T) of the allocator's tensions at a known pose
    give that pose back to 1e-9 m (the sag of w = 1e-9 N/m is ~1e-12 m)."""
    s = load_scenario(CIRCLE, text="{plant: {model: elastic}, allocator: {t_min: 100.0}}")
    rope = controller_rope(s)
    assert rope.weight_per_length == STRAIGHT_ROPE_WEIGHT
    EA = s.plant.cable.axial_stiffness()
    assert rope.axial_stiffness == EA
    allocator = make_allocator(s)
    for p in ([3.0, -2.0, 5.0], [-12.0, 8.0, 20.0], [0.0, 0.0, 40.0]):
        p = np.array(p)
        J = allocator.jacobian(np.concatenate([p, np.zeros(9)]))
        w = required_wrench(s.plant.mass)
        T = allocator.allocate(J, w).tensions
        free = s.geometry.cable_lengths(p) * EA / (EA + T)
        fk = sagging_forward_kinematics(s.geometry, free, rope, guess=(p + 0.01, np.zeros(3)),
                                        wrench=J @ T)
        assert fk.status == "ok"
        assert np.abs(fk.position - p).max() < 1e-9 and np.abs(fk.rpy).max() < 1e-9
    catenary = load_scenario(CIRCLE)
    assert controller_rope(catenary).weight_per_length == catenary.plant.cable.weight()


@pytest.mark.parametrize("controller", ["composite", "lqr_scheduled", "cascade"])
def test_each_controller_runs_on_the_estimate_of_the_elastic_plant(controller):
    """The estimator on the elastic plant's encoders (the reels' free lengths, 20-bit, read at
    100 Hz, with the ropes' stretch): each controller tracks the first 0.4 s of the on-path
    start within 1 mm, the estimate within 20 µm of the true pose at every log sample."""
    result = _case(controller, "elastic", 0.4)
    assert not result.partial, result.message
    estimate = result.signals["estimated_state"][:, :3]
    assert np.abs(estimate - result.position).max() < 2e-5
    assert np.linalg.norm(result.position_error(), axis=1).max() < 1e-3


def test_the_lqr_is_designed_on_the_true_state_of_the_elastic_twin():
    s = load_scenario(CIRCLE, text=comparison.case_overrides("lqr_scheduled", "catenary"))
    twin = design_twin(s)
    assert (twin.plant.model, twin.estimator.source, twin.controller.kind) == (
        "elastic", "true_state", "computed_torque")
    assert twin.plant.cable == s.plant.cable and twin.allocator == s.allocator
    assert computed_torque_twin(s).plant.model == "catenary"     # certification keeps the plant


def test_motor_torques_and_reel_rates_against_the_allocation_and_the_cables_kinematics():
    """On the elastic plant under the cascade: the logged reel rates against −L̇/r of the
    logged end-effector motion (L̇ = −û · v, the stretch rate is below 0.5 %), and for computed
    torque through the QP allocator, the motors' torque against τ = r T of the commanded
    tensions (the allocator outputs both); the power is τ θ̇ and the summary holds its peaks."""
    s = load_scenario(CIRCLE, text=comparison.case_overrides("cascade", "elastic"), duration=1.0)
    s.trajectory.ramp_time = 1.0
    r = simulate(s)
    late = r.t > 0.8
    rates = np.array([(s.geometry.unit_vectors(p) @ v) / s.plant.reel_radius   # û: to the anchor
                      for p, v in zip(r.position[late], r.velocity[late])])
    assert np.abs(rates).max() > 0.1
    np.testing.assert_allclose(r.reel_rates[late], rates, atol=5e-3 * np.abs(rates).max())
    P = r.motor_power()
    np.testing.assert_allclose(P, r.motor_torques * r.reel_rates)
    summary = r.summary()
    assert summary["peak_motor_torque"] == pytest.approx(np.abs(r.motor_torques).max())
    assert summary["peak_total_power"] == pytest.approx(P.sum(axis=1).max())
    assert summary["peak_braking_power"] == pytest.approx((-P).max())

    ct = load_scenario(CIRCLE, text="{plant: {model: elastic}, allocator: {t_min: 100.0}, "
                       "controller: {kind: computed_torque, omega_n: 5.0}, "
                       "estimator: {source: true_state}}", duration=0.1)
    result = simulate(ct)
    np.testing.assert_allclose(result.motor_torques, ct.plant.reel_radius * result.tensions,
                               rtol=1e-12, atol=1e-9)
    rigid = simulate(load_scenario(DIAGRAMS / "paper_circle_ramp_in.yaml", duration=0.05))
    assert rigid.motor_torques is None and "peak_motor_torque" not in rigid.summary()


def test_rms_tracking_error_is_over_the_samples_after_the_ramp_in():
    r = _case("cascade", "elastic", 0.3)
    assert r.summary()["rms_error_tracking"] is None          # the ramp-in lasts 10 s
    r.scenario.trajectory.ramp_time = 0.1
    e = np.linalg.norm(r.position_error(), axis=1)[r.t >= 0.1]
    assert r.rms_error_tracking() == pytest.approx(np.sqrt(np.mean(e ** 2)), rel=1e-12)


def test_a_diverging_loop_is_stopped_at_max_error_and_a_stable_one_is_not():
    """Computed torque at the paper's ω_n = 50 on the elastic plant (unstable, as the
    certification finds) is stopped where its error passes 0.2 m, with a "diverged" event; the
    cascade under the same limit runs to its end."""
    r = _case("computed_torque", "elastic", 2.0, max_error=0.2)
    assert r.partial and [e.kind for e in r.events][-1] == "diverged"
    assert r.t[-1] < 1.9 and "max_error" in r.message
    e = np.linalg.norm(r.position_error(), axis=1)
    assert 0.05 < e.max() <= 0.2
    ok = _case("cascade", "elastic", 0.3, max_error=0.2)
    assert not ok.partial and ok.t[-1] == pytest.approx(0.3)


def test_compare_runs_the_cases_on_a_pool_and_the_command_writes_one_set(tmp_path, capsys):
    out = tmp_path / "compare"
    code = main(["compare", str(CIRCLE), "--controllers", "computed_torque", "cascade",
                 "--plants", "elastic", "--duration", "1.5", "--max-error", "0.2",
                 "--workers", "2", "--out", str(out)])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    rows = {row["controller"]: row for row in summary["rows"]}
    assert rows["computed_torque"]["status"] == "diverged"
    assert rows["cascade"]["status"] == "ok" and rows["cascade"]["peak_error"] < 1e-4
    assert rows["cascade"]["peak_error_tracking"] is None     # 1.5 s is inside the ramp-in
    header = (out / "comparison.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["controller", "plant", "path"] and "peak_motor_power" in header
    assert sorted(p.name for p in out.iterdir()) == ["comparison.csv", "comparison.png",
                                                     "summary.json"]
    capsys.readouterr()
    assert main(["compare", "--controllers", "pid", "--out", str(tmp_path / "x")]) == 2
    assert "controller = 'pid'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


_RUN_CASE = comparison.run_case


def _raises_for_the_cascade(path, controller, plant, duration=None, max_error=0.1,
                            overrides=None):
    """`run_case`, but the cascade's case raises (module level: a spawned worker unpickles
    it)."""
    if controller == "cascade":
        raise RuntimeError("the cascade's set-points could not be built\nsecond line")
    return _RUN_CASE(path, controller, plant, duration, max_error, overrides)


def test_a_case_that_raises_is_a_failed_row_and_the_others_run(tmp_path, monkeypatch, capsys):
    """Two cases on the command's process pool (one worker), the cascade's raising: its row
    is "failed" with the cause (the message's first line), counted in summary.json; computed
    torque's 0.3 s run, inside the 10 s ramp-in, prints its peak error over the run (no NaN)."""
    import csv

    monkeypatch.setattr(comparison, "run_case", _raises_for_the_cascade)
    out = tmp_path / "compare"
    assert main(["compare", str(CIRCLE), "--controllers", "computed_torque", "cascade",
                 "--plants", "elastic", "--duration", "0.3", "--workers", "1",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed_cases"] == 1 and summary["failure_causes"] == {"RuntimeError": 1}
    rows = {row["controller"]: row for row in summary["rows"]}
    assert rows["cascade"]["status"] == "failed" and rows["cascade"]["failure"] == "RuntimeError"
    assert rows["cascade"]["message"] == "RuntimeError: the cascade's set-points could not be built"
    assert rows["cascade"]["peak_error"] is None
    assert rows["computed_torque"]["status"] == "ok" and rows["computed_torque"]["failure"] == ""
    assert 0.0 < rows["computed_torque"]["peak_error"] < 0.1
    table = {row["controller"]: row for row in csv.DictReader((out / "comparison.csv").open())}
    assert table["cascade"]["message"] == rows["cascade"]["message"]
    assert "nan" not in printed
    whole = rows["computed_torque"]["peak_error"]            # in the files' unit and words
    assert f"peak_error {whole:.4g} m (over the run; it ends inside the ramp-in)" in printed
    assert "1 failed (RuntimeError 1)" in printed


def test_compares_set_goes_on_every_case_after_the_cases_own(tmp_path, capsys):
    path = DIAGRAMS / "realistic_circle_z3.yaml"
    scenario = comparison.case_scenario(path, "lqr_scheduled", "catenary",
                                        overrides="{trajectory: {period: 120}, "
                                                  "allocator: {t_min: 600}}")
    assert scenario.trajectory.period == 120.0
    assert scenario.allocator.t_min == 600.0          # the user's, after the plant's 500 N
    assert scenario.controller.kind == "lqr_scheduled" and scenario.plant.model == "catenary"
    assert main(["compare", str(path), "--set", "{controller: {omega_n: -5}}", "--out",
                 str(tmp_path / "c"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "with --set" in err and "omega_n" in err and len(err.strip().splitlines()) == 1
