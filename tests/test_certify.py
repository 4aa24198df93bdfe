"""Certification over the workspace (`c4drake.studies.certify`) and the scheduled LQR
(`c4drake.control.lqr`, `ScheduledLqrController`): margins against brute force, the paper's computed
torque unstable and the LQR stable on the elastic plant, nonlinear runs agreeing."""

import dataclasses

import numpy as np
import pytest

from c4drake.control.lqr import GainSchedule
from c4drake.errors import InputError
from c4drake.scenario import load_scenario
from c4drake.studies import certify as cert
from c4drake.studies.executors import RecyclingProcessPool

ELASTIC = ("{plant: {model: elastic}, allocator: {t_min: 100}, controller: {period: 0.001}}")
LQR = ("{plant: {model: elastic}, allocator: {t_min: 100}, controller: {period: 0.001, "
       "kind: lqr_scheduled, schedule: {grid: 2, extent: 6}}}")
POINT = [5.0, 3.0, 3.0]


class InProcess:
    """A synchronous executor (concurrent.futures interface) for small grids in tests."""

    def submit(self, fn, *args):
        import concurrent.futures

        future = concurrent.futures.Future()
        future.set_result(fn(*args))
        return future

    def shutdown(self, wait=True):
        pass


def _brute_force_delay(Phi, Gamma, K, d_max=30):
    for d in range(d_max + 1):
        if cert.spectral_radius(cert.delayed_loop(Phi, Gamma, K, d)) >= 1.0 - 1e-9:
            return d - 1
    return np.inf


@pytest.mark.parametrize("a, b, k", [(1.0, 1.0, -0.5), (1.0, 1.0, -0.1), (0.9, 0.5, -0.3)])
def test_scalar_loop_margins_match_the_closed_form_and_the_delay_line(a, b, k):
    Phi, Gamma, K = np.array([[a]]), np.array([[b]]), np.array([[k]])
    lower, upper = cert.gain_margins(Phi, Gamma, K)
    # x+ = (a + c b k) x is stable for −1 < a + c b k < 1: c < (−1 − a) / (b k).
    assert upper == pytest.approx((-1.0 - a) / (b * k), rel=2e-3)
    assert lower == pytest.approx(max((1.0 - a) / (b * k), 0.0) if (1.0 - a) / (b * k) > 0.01
                                  else 0.0, abs=2e-3)
    d, checked = cert.delay_margin(Phi, Gamma, K)
    assert d == _brute_force_delay(Phi, Gamma, K)
    assert checked


def test_delay_margin_of_an_oscillator_matches_the_delay_line():
    dt, w = 0.01, 5.0
    Phi = np.array([[1.0, dt], [-w**2 * dt, 1.0 - 0.02 * dt]])
    Gamma = np.array([[0.0], [dt]])
    K = -np.array([[20.0, 8.0]])
    d, checked = cert.delay_margin(Phi, Gamma, K)
    assert 1 <= d <= 30
    assert d == _brute_force_delay(Phi, Gamma, K)
    assert checked


def test_unstable_loop_has_no_margins():
    Phi, Gamma, K = np.array([[1.0]]), np.array([[1.0]]), np.array([[-2.5]])
    assert cert.gain_margins(Phi, Gamma, K) == (0.0, 0.0)
    assert cert.delay_margin(Phi, Gamma, K) == (0, True)


def test_gain_schedule_interpolates_between_nodes():
    axes = ([0.0, 2.0], [0.0, 1.0], [3.0])
    K = np.zeros((2, 2, 1, 6, 12))
    K[1, 0, 0] = 1.0
    K[1, 1, 0] = 3.0
    schedule = GainSchedule(axes, K)
    assert np.allclose(schedule.gain([2.0, 0.0, 3.0]), 1.0)
    assert np.allclose(schedule.gain([1.0, 0.5, 3.0]), (0 + 1 + 0 + 3) / 4)
    assert np.allclose(schedule.gain([9.0, 9.0, 7.0]), 3.0)   # beyond the grid: the edge
    with pytest.raises(InputError, match="ascending"):
        GainSchedule(([1.0, 0.0], [0.0, 1.0], [3.0]), K)


def test_paper_computed_torque_is_unstable_and_the_lqr_stable_at_a_point():
    ct = load_scenario("diagrams/paper_circle_ramp_in.yaml", ELASTIC)
    bad = cert.certify_point(ct, POINT)
    assert bad["spectral_radius"] > 1.01            # 1.022 measured at ω_n = 50 rad/s
    assert bad["gain_margin"] == 0.0 and bad["delay_margin_samples"] == 0
    lqr = load_scenario("diagrams/paper_circle_ramp_in.yaml", LQR)
    good = cert.certify_point(lqr, POINT)
    assert 0.99 < good["spectral_radius"] < 1.0 - 1e-6
    assert good["gain_margin"] >= 2.0
    assert good["delay_margin_samples"] >= 1 and good["delay_checked"]


def test_lqr_jacobian_is_minus_the_scheduled_gain_through_drake():
    from c4drake.design.linearization import OperatingPoint
    from c4drake.design.lqr_schedule import computed_torque_twin, design_schedule

    lqr = load_scenario("diagrams/paper_circle_ramp_in.yaml", LQR)
    schedule = design_schedule(lqr)
    point = OperatingPoint(computed_torque_twin(lqr), POINT)
    jacobian = cert.controller_state_jacobian(lqr, point, schedule)
    assert np.allclose(jacobian, -schedule.gain(POINT), rtol=1e-9, atol=1e-9 * np.abs(
        schedule.gain(POINT)).max())


def test_nonlinear_runs_agree_with_the_linear_verdict():
    ct = load_scenario("diagrams/paper_circle_ramp_in.yaml", ELASTIC)
    lqr = load_scenario("diagrams/paper_circle_ramp_in.yaml", LQR)
    assert cert.nonlinear_check(ct, POINT, duration=0.3).verdict == "diverges"
    settled = cert.nonlinear_check(lqr, POINT, duration=0.3)
    assert settled.verdict == "settles"
    assert settled.final_peak_error < 0.1 * settled.initial_error


def test_layer_points_are_wrench_feasible_and_enough():
    scenario = load_scenario("diagrams/paper_circle_ramp_in.yaml", ELASTIC)
    points = cert.layer_points(scenario, 0.0, 3.0, 50)
    assert len(points) >= 50 and np.all(points[:, 2] == 3.0)
    with pytest.raises(InputError, match="above the lower pulleys"):
        cert.layer_points(scenario, 5.0, 3.0)


def test_certify_on_the_recycling_pool_beyond_two_batches():
    """7 points on one worker recycled every 2 tasks: 4 pools, every result back."""
    scenario = load_scenario("diagrams/paper_circle_ramp_in.yaml",
                             "{controller: {period: 0.01, omega_n: 10}}")
    pool = RecyclingProcessPool(1, tasks_per_worker=2)
    try:
        result = cert.certify(scenario, points_per_layer=7, executor=pool,
                              extent=10.0)
    finally:
        pool.shutdown()
    assert pool.pools_started >= 4
    assert len(result.positions) >= 7 and result.stable.all()
    # rigid plant, exact model: the designed double pole e^{−ω_n Δt} sampled, to 1e-3
    assert np.allclose(result.spectral_radius, np.exp(-0.1), atol=2e-2)


def test_certify_refuses_continuous_control_and_bad_layers(tmp_path):
    from c4drake.cli import main

    scenario = load_scenario("diagrams/paper_circle_ramp_in.yaml")
    with pytest.raises(InputError, match="controller.period"):
        cert.certify(scenario, executor=InProcess())
    assert main(["certify", "diagrams/paper_circle_ramp_in.yaml", "--layers", "3",
                 "--out", str(tmp_path / "x")]) == 2
    assert main(["certify", "diagrams/paper_circle_ramp_in.yaml", "--set",
                 "{controller: {kind: lqr}}", "--out", str(tmp_path / "y")]) == 2
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_certify_command_writes_one_set(tmp_path, capsys):
    from c4drake.cli import main

    out = tmp_path / "cert"
    assert main(["certify", "diagrams/paper_circle_ramp_in.yaml", "--set",
                 "{controller: {period: 0.01, omega_n: 10}}", "--points", "3", "--workers",
                 "1", "--nonlinear", "1", "--model-error", "1", "--out", str(out)]) == 0
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert summary["overall"]["all_stable"] and summary["overall"]["certified_points"] >= 3
    assert summary["nonlinear"] == {"points": 1, "all_agree": True,
                                    "verdicts": [["stable", "settles"]]}
    assert summary["model_error"]["cases"] == 16 and summary["model_error"]["stable"] == 16
    assert len((out / "model_error.csv").read_text().splitlines()) == 17
    assert sorted(p.name for p in out.iterdir()) == sorted(summary["files"])
    assert "under model error (1 points × 16 corners): 16 of 16 stable" in capsys.readouterr().out


def test_summary_reports_the_peak_error_after_the_ramp_in():
    from c4drake.run.simulation import simulate

    scenario = load_scenario("diagrams/paper_circle_ramp_in.yaml")
    scenario = dataclasses.replace(scenario, duration=0.6, trajectory=dataclasses.replace(
        scenario.trajectory, ramp_time=0.3))
    result = simulate(scenario)
    summary = result.summary()
    e = np.linalg.norm(result.position_error(), axis=1)
    assert summary["peak_error_tracking"] == pytest.approx(e[result.t >= 0.3].max(), rel=1e-12)
    short = simulate(dataclasses.replace(scenario, duration=0.2)).summary()
    assert short["peak_error_tracking"] is None          # the run ended during the ramp-in


def test_lqr_at_a_non_smooth_corner_stabilises_both_pieces():
    """At (24, 24, 18) m with the lower pulleys at 15 m two smooth pieces of the allocation
    meet; the LQR of either piece alone leaves the other unstable (spectral radius 1.52)."""
    from c4drake.design.linearization import OperatingPoint
    from c4drake.design.lqr_schedule import computed_torque_twin, lqr_at, wrench_model

    scenario = cert.layer_scenario(load_scenario("diagrams/lqr_circle_elastic.yaml",
                                                 check_motion=False), 15.0)
    corner = [24.0, 24.0, 18.0]
    point = OperatingPoint(computed_torque_twin(scenario), corner)
    assert len(point.pieces) == 2
    K = lqr_at(scenario, corner)
    for piece in range(2):
        A_w, B_w = wrench_model(point, 0.001, piece)
        assert cert.spectral_radius(A_w - B_w @ K) < 1.0 - 1e-4


def test_the_gain_tools_refuse_the_lqr_in_one_line(capsys):
    from c4drake.cli import main

    assert main(["linearize", "diagrams/lqr_circle_elastic.yaml", "--at", "5", "3", "3",
                 "--set", "{controller: {schedule: {grid: 2, extent: 6}}}"]) == 2
    error = capsys.readouterr().err
    assert "controller.kind = 'lqr_scheduled'" in error and len(error.splitlines()) == 1


def test_a_non_smooth_operating_point_leaves_no_stale_drake_system():
    """`OperatingPoint` keeps the `NonSmoothAllocation` it caught; with its traceback the
    frames kept the Python side of an AutoDiffXd allocator that Drake's `Linearize` had freed,
    and pydrake then returned that stale object for new systems built at its address
    ("the Context given as an argument was not created for this InputPort")."""
    import gc

    from c4drake.systems.computed_torque import ComputedTorqueController
    from c4drake.design.linearization import OperatingPoint
    from c4drake.design.lqr_schedule import computed_torque_twin

    scenario = cert.layer_scenario(load_scenario("diagrams/lqr_circle_elastic.yaml",
                                                 check_motion=False), 15.0)
    points = [OperatingPoint(computed_torque_twin(scenario), [24.0, 24.0, 18.0])
              for _ in range(3)]
    assert all(point.non_smooth is not None for point in points)
    gc.collect()
    for _ in range(200):
        system = ComputedTorqueController(100.0, [10.0, 10.0, 10.0]).ToAutoDiffXd()
        context = system.CreateDefaultContext()
        assert system.num_input_ports() == 4
        system.get_input_port(0).FixValue(context, np.zeros(3))


def test_certify_is_identical_in_process_and_on_dask():
    distributed = pytest.importorskip("dask.distributed")
    scenario = load_scenario("diagrams/paper_circle_ramp_in.yaml",
                             "{controller: {period: 0.01, omega_n: 10}}")
    here = cert.certify(scenario, points_per_layer=3, executor=InProcess(), extent=10.0)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask = cert.certify(scenario, points_per_layer=3, executor=client.get_executor(),
                            extent=10.0)
    for name in ("positions", "spectral_radius", "gain_margin", "delay_margin_samples"):
        np.testing.assert_array_equal(getattr(dask, name), getattr(here, name))


def test_certification_under_model_error_at_the_corners_of_the_box():
    """The rigid plant under computed torque (ω_n = 10, Δt = 0.01 s) drawn at the 16 corners of
    the model-error box, the controller nominal: the ropes' EA and the reels' inertia do not
    enter a rigid loop (identical radii), and a plant 10 % lighter speeds the translational loop
    to s² + r k_v s + r k_p with r = m_c / m_p = 1/0.9 — a real pole at −7.60 /s, so
    ρ ≈ e^{−7.60 Δt} = 0.927 (the CG offset's coupling moves it by < 0.015)."""
    from c4drake.studies.monte_carlo import ModelErrorSpread

    scenario = load_scenario("diagrams/paper_circle_ramp_in.yaml",
                             "{controller: {period: 0.01, omega_n: 10}}")
    nominal = cert.certify(scenario, points_per_layer=3, executor=InProcess(), extent=10.0)
    corners = cert.model_error_corners()
    assert corners.shape == (16, 7) and np.all(corners[:, 6] == 0.0)
    assert {tuple(np.round(c[:3], 9)) for c in corners} == {
        (m, e, j) for m in (1.1, 0.9) for e in (1.2, 0.8) for j in (1.2, 0.8)}
    assert set(np.round(corners[:, 3], 9)) == {0.05, -0.05}
    rows, used = cert.certify_model_error(nominal, 1, executor=InProcess())
    np.testing.assert_array_equal(used, corners)
    rho = {tuple(np.round(used[j][[0, 3]], 9)): [] for _, j, _ in rows}
    for _, j, result in rows:
        rho[tuple(np.round(used[j][[0, 3]], 9))].append(result["spectral_radius"])
    for radii in rho.values():
        assert np.ptp(radii) < 1e-12                 # EA and J_r: no effect on a rigid loop
    r = 1.0 / 0.9
    slowest = np.roots([1.0, 20.0 * r, 100.0 * r]).real.max()
    light = max(rho[(0.9, 0.05)][0], rho[(0.9, -0.05)][0])
    assert light > nominal.spectral_radius.max()
    assert abs(light - np.exp(slowest * 0.01)) < 0.015
    summary = cert.model_error_summary(rows, 0.01)
    assert summary["cases"] == 16 and summary["stable"] == 16
    assert summary["worst_spectral_radius"] == pytest.approx(max(
        result["spectral_radius"] for _, _, result in rows))
    with pytest.raises(InputError, match="mass"):
        cert.model_error_corners(ModelErrorSpread(mass=1.5))


@pytest.mark.parametrize("failure", ["SaturatedAllocation", "NoEquilibrium"])
def test_a_schedule_node_saturated_on_the_way_to_its_equilibrium_takes_the_nearest_gains(
        monkeypatch, failure):
    """Issue 26: under model error the Newton search for the loop's equilibrium near a grid
    corner can cross a saturated allocation (`SaturatedAllocation`, not its subclass
    `SaturatedPoint` for a node saturated at rest) or not converge (`NoEquilibrium`; both
    seen at (−24, 24, 3) m in the Monte-Carlo of lqr_circle_elastic.yaml); the node takes the
    gains of the nearest node held, 1 m above it, as a saturated node does."""
    from c4drake.errors import SaturatedAllocation
    from c4drake.design import lqr_schedule
    from c4drake.design.linearization import NoEquilibrium

    error = {"SaturatedAllocation": SaturatedAllocation, "NoEquilibrium": NoEquilibrium}[failure]

    scenario = load_scenario("diagrams/lqr_circle_elastic.yaml",
                             "{controller: {schedule: {grid: 3, heights: [3.0, 4.0]}}}")
    x, y, z = lqr_schedule.schedule_axes(scenario)
    corner = np.array([x[0], y[-1], z[0]])

    def lqr_at(s, p, period=None):                  # a gain that says where it was designed
        if np.allclose(p, corner):
            raise error(f"{failure} at {p.tolist()}")
        return np.full((6, 2), p[0] + 100.0 * p[1] + 1e4 * p[2])

    monkeypatch.setattr(lqr_schedule, "lqr_at", lqr_at)
    schedule = lqr_schedule.design_schedule(scenario)
    above = corner + [0.0, 0.0, 1.0]
    np.testing.assert_array_equal(schedule.gains[0, -1, 0], lqr_at(scenario, above))
    np.testing.assert_array_equal(schedule.gains[0, -1, 1], lqr_at(scenario, above))
    np.testing.assert_array_equal(schedule.gains[1, 1, 0], lqr_at(scenario, [0.0, 0.0, 3.0]))


def test_a_point_or_case_whose_certification_raises_is_recorded_and_the_others_go_on(
        tmp_path, monkeypatch, capsys):
    """The rigid loop (ω_n = 10, Δt = 0.01 s) at 3 points, its linearisation made to raise at
    the second point and for every plant 10 % heavier (8 of the 16 model-error corners), and
    the nonlinear check to raise: each is recorded with its cause (the message's first line),
    counted in summary.json, written in the CSV files; the other points keep their verdicts."""
    import csv
    import json

    from c4drake.cli import main

    scenario = load_scenario("diagrams/paper_circle_ramp_in.yaml",
                             "{controller: {period: 0.01, omega_n: 10}}")
    nominal = cert.certify(scenario, points_per_layer=3, executor=InProcess(), extent=10.0)
    bad, real = nominal.positions[1], cert.sampled_loop

    def sampled_loop(s, p, schedule=None):
        if np.allclose(p, bad) or s.plant.mass > 1.05 * scenario.plant.mass:
            raise RuntimeError("no linearisation here\nsecond line")
        return real(s, p, schedule)

    def nonlinear_check(*args):
        raise RuntimeError("the regulating loop could not be built")

    monkeypatch.setattr(cert, "sampled_loop", sampled_loop)
    monkeypatch.setattr(cert, "nonlinear_check", nonlinear_check)
    monkeypatch.setattr(cert, "default_executor", lambda *a: InProcess())
    result = cert.certify(scenario, points_per_layer=3, executor=InProcess(), extent=10.0)
    n = len(result.positions)
    assert result.failures == ["", "RuntimeError: no linearisation here"] + [""] * (n - 2)
    held = np.arange(n) != 1
    np.testing.assert_array_equal(result.spectral_radius[held], nominal.spectral_radius[held])
    assert not result.saturated[1] and not result.stable[1] and result.stable[held].all()
    assert 1 not in cert.least_stable(result, n)
    summary = result.summary()
    assert summary["failure_causes"] == {"RuntimeError": 1}
    assert (summary["overall"]["failed_points"], summary["overall"]["certified_points"],
            summary["overall"]["all_stable"]) == (1, n - 1, True)

    out = tmp_path / "cert"
    assert main(["certify", "diagrams/paper_circle_ramp_in.yaml", "--set",
                 "{controller: {period: 0.01, omega_n: 10}}", "--points", "3", "--extent", "10",
                 "--nonlinear", "1", "--model-error", "1", "--out", str(out)]) == 1
    captured = capsys.readouterr()
    printed = captured.out
    assert "of 1 nonlinear runs, 0 disagree with the linear verdict and 1 could not be run" in (
        captured.err)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["overall"]["failed_points"] == 1
    assert summary["model_error"]["cases"] == 16 and summary["model_error"]["failed"] == 8
    assert summary["model_error"]["failure_causes"] == {"RuntimeError": 8}
    assert summary["model_error"]["stable"] == summary["model_error"]["certified"] == 8
    assert summary["nonlinear"]["verdicts"] == [["stable", "failed"]]
    assert not summary["nonlinear"]["all_agree"]
    rows = list(csv.DictReader((out / "certification.csv").open()))
    assert [row["failure"] for row in rows] == result.failures
    corners = list(csv.DictReader((out / "model_error.csv").open()))
    assert sum(row["failure"] == "RuntimeError: no linearisation here" for row in corners) == 8
    assert ("RuntimeError: the regulating loop could not be built"
            in (out / "nonlinear.csv").read_text())
    assert f"point at {np.round(bad, 2).tolist()} m failed: RuntimeError" in printed
    assert "1 failed" in printed and "8 failed" in printed


def _loop_eigenvalues_one(Phi, Gamma, K, theta):
    """The eigenvalues of L(e^{jθ}) = K (e^{jθ} I − Φ)⁻¹ Γ at one frequency, by decreasing
    modulus: the per-frequency reference of `loop_eigenvalues`."""
    L = K @ np.linalg.solve(np.exp(1j * theta) * np.eye(len(Phi)) - Phi, Gamma)
    lam = np.linalg.eigvals(L)
    return lam[np.argsort(-np.abs(lam))]


def _critical_delay_one(Phi, Gamma, K, num_frequencies=cert.NUM_FREQUENCIES):
    """d* as the sweep and bisection one frequency at a time (the reference of the batched
    `critical_delay`)."""
    thetas = np.pi * np.logspace(-5, 0, num_frequencies)
    moduli = np.array([np.abs(_loop_eigenvalues_one(Phi, Gamma, K, t)) for t in thetas])
    best = np.inf
    for i in range(moduli.shape[1]):
        side = moduli[:, i] > 1.0
        for j in np.flatnonzero(side[:-1] != side[1:]):
            lo, hi = thetas[j], thetas[j + 1]
            for _ in range(40):
                mid = np.sqrt(lo * hi)
                if (abs(_loop_eigenvalues_one(Phi, Gamma, K, mid)[i]) > 1.0) == side[j]:
                    lo = mid
                else:
                    hi = mid
            theta = np.sqrt(lo * hi)
            phase = np.angle(_loop_eigenvalues_one(Phi, Gamma, K, theta)[i]) % (2.0 * np.pi)
            best = min(best, phase / theta)
    return float(best)


def test_the_batched_frequency_sweep_equals_one_frequency_at_a_time():
    """Random stable loops (8 states, 3 inputs) and a stack of frequencies longer than a batch:
    each row the eigenvalues of its own frequency to 1e-12 (numpy factors each matrix of a
    stack as one matrix: equal in practice), and d* of the sweep the same to 1e-10."""
    rng = np.random.default_rng(28)
    for _ in range(4):
        Phi = rng.normal(size=(8, 8))
        Phi *= 0.95 / np.max(np.abs(np.linalg.eigvals(Phi)))
        Gamma, K = rng.normal(size=(8, 3)), 0.3 * rng.normal(size=(3, 8))
        thetas = np.pi * rng.uniform(1e-4, 1.0, cert.FREQUENCY_BATCH + 7)
        batch = cert.loop_eigenvalues(Phi, Gamma, K, thetas)
        one = np.array([_loop_eigenvalues_one(Phi, Gamma, K, t) for t in thetas])
        np.testing.assert_allclose(batch, one, rtol=1e-12, atol=1e-14)
        assert cert.critical_delay(Phi, Gamma, K, 200) == pytest.approx(
            _critical_delay_one(Phi, Gamma, K, 200), rel=1e-10, abs=0.0)
