"""The cascade controller (`c4drake.control.cascade`, `CascadeController`, `controller.kind: cascade`):
its laws against their closed forms, the set-points against the independent forward
kinematics, its certified linear loop against the nonlinear simulation, and short closed-loop
runs on the elastic and the sagging plants with measured feedback."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from c4drake.build import controller_rope, make_joint_reference, make_plant
from c4drake.control import cascade, cascade_kernels
from c4drake.errors import InputError
from c4drake.model.kinematics import sagging_forward_kinematics
from c4drake.model.wrench import required_wrench
from c4drake.scenario import load_scenario
from c4drake.run.simulation import simulate
from c4drake.studies.cascade_loop import cascade_loop
from c4drake.studies.certify import certify_point, nonlinear_check, regulate
from c4drake.systems import cascade_controller, state_estimator
from c4drake.systems.cascade_controller import CascadeController

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
REALISTIC = DIAGRAMS / "realistic_circle_z3.yaml"


def _scenario(overrides=None, duration=None):
    return load_scenario(REALISTIC, overrides, duration=duration)


def test_inner_law_gives_the_second_order_error_dynamics():
    rng = np.random.default_rng(3)
    gains = cascade.CascadeGains(inner_bandwidth=70.0, inner_damping=0.8)
    r, J = 0.1, 0.2
    ell_d, rate_d, accel_d, T_d = rng.normal(size=(4, 12))
    ell, rate, T = ell_d + 1e-3 * rng.normal(size=12), rng.normal(size=12), T_d + rng.normal(
        size=12)
    tau = cascade.winch_torques((ell_d, rate_d, accel_d, T_d), ell, rate, gains, r, J)
    accel = -(r / J) * (tau - r * T)                       # ℓ̈ = −r θ̈, J θ̈ = τ − r T
    e, de, dde = ell - ell_d, rate - rate_d, accel - accel_d
    np.testing.assert_allclose(dde + gains.kd * de + gains.kp * e, (r * r / J) * (T - T_d),
                               rtol=1e-10, atol=1e-10)


def test_alpha_beta_observer_follows_a_ramp_without_error_and_refuses_a_fast_bandwidth():
    gains = cascade.CascadeGains(observer_bandwidth=600.0)
    dt = 1e-3
    l1, l2 = cascade.observer_gains(gains, dt)
    ell, rate = np.zeros(2), np.zeros(2)
    for k in range(400):
        ell, rate = cascade.observer_step(ell, rate, np.array([1.0, -2.0]) * k * dt + 5.0, dt,
                                          l1, l2)
    np.testing.assert_allclose(rate, [1.0, -2.0], atol=1e-9)
    np.testing.assert_allclose(ell, np.array([1.0, -2.0]) * 399 * dt + 5.0, atol=1e-12)
    with pytest.raises(InputError, match="observer_bandwidth"):
        cascade.observer_gains(cascade.CascadeGains(observer_bandwidth=1500.0), dt)


def test_elastic_setpoints_stretch_to_the_chords_and_hold_the_wrench():
    s = _scenario("{plant: {model: elastic}, estimator: {source: true_state}}")
    p, w = np.array([5.0, -3.0, 4.0]), required_wrench(s.plant.mass)
    from c4drake.model.allocation import Allocator
    allocator = Allocator(s.allocator.make_method(12), s.allocator.saturation, s.plant.mass)
    EA = s.plant.cable.axial_stiffness()
    ell, T, ok, _ = cascade.elastic_setpoints(s.geometry, allocator, EA)(p, w, None)
    assert ok and T.min() >= s.allocator.t_min - 1e-9
    np.testing.assert_allclose(ell * (1.0 + T / EA), s.geometry.cable_lengths(p), rtol=1e-14)
    np.testing.assert_allclose(s.geometry.jacobian(p) @ T, w, atol=1e-6)


def test_sagging_setpoints_are_inverted_by_the_forward_kinematics():
    s = _scenario(duration=4.0)
    reference = make_joint_reference(s)
    rope = controller_rope(s)
    for t in (0.0, 1.3, 2.7, 4.0):
        p = s.trajectory.evaluate(t)[0]
        fk = sagging_forward_kinematics(s.geometry, reference.at(t)[0], rope,
                                        wrench=reference.wrench(t))
        assert fk.ok
        np.testing.assert_allclose(fk.position, p, atol=1e-6)
        np.testing.assert_allclose(fk.rpy, 0.0, atol=1e-6)
    assert reference.ok.all() and reference.tensions.min() >= 500.0 - 1e-6
    # the winches hold the pulley tensions plus the dashpots, under 1 N here
    assert 0.0 < np.abs(reference.dashpots).max() < 1.0


def test_dashpots_are_the_plants_but_along_the_chords():
    """`dashpot_forces` against the catenary plant's cables, taut at 600 N at the winches and
    stretching at ≈ 0.1 m/s: the winches see the same d_k (to 1e-9 N); on the end-effector the
    plant's dashpots act along the cables' end tangents t̂_k, `dashpot_forces` takes the chords
    L̂_k (the sag angle, < 0.1 rad here, is its whole difference: to 1e-9)."""
    s = _scenario()
    plant = make_plant(s)
    cable = plant.cable
    g = s.geometry
    rng = np.random.default_rng(5)
    p, v = np.array([3.0, 2.0, 6.0]), 0.1 * rng.normal(size=3)
    free_rates = 0.1 * rng.normal(size=12)
    d, wrench = cascade.dashpot_forces(g, cable.damping, p, v, free_rates)
    unit = g.unit_vectors(p)
    rates = -unit @ v                                       # L̇ = −L̂ · v
    attachments = g.attachment_points(p)
    rest = cable.rest_state_between(attachments, g.anchor_points(), np.full(12, 600.0))
    state = np.concatenate([rest[:12], -free_rates / cable.reel_radius])  # ℓ̇ = −r θ̇
    ell = cable.unstretched_lengths - cable.reel_radius * rest[:12]
    forces, tensions = cable.forces(attachments, g.anchor_points(), unit, None, rates, state,
                                    None)
    static = cable.solve(attachments, g.anchor_points(), ell)
    assert np.abs(d).max() > 1.0 and np.all(static.tension_at_start + d[0] > 0.0)
    np.testing.assert_allclose(d[0], tensions - static.tension_at_end, rtol=1e-9, atol=1e-9)
    tangent = static.force_on_start / static.tension_at_start[:, None]
    assert np.arccos((tangent * unit).sum(axis=1)).max() < 0.1
    arms = attachments - p
    extra = forces - static.force_on_start
    off_chord = d[0][:, None] * (tangent - unit)
    np.testing.assert_allclose(
        wrench[0] + np.concatenate([off_chord.sum(0), np.cross(arms, off_chord).sum(0)]),
        np.concatenate([extra.sum(0), np.cross(arms, extra).sum(0)]), rtol=1e-9, atol=1e-9)


def test_joint_reference_splines_and_holds():
    t = np.linspace(0.0, 2.0, 201)
    lengths = np.stack([np.sin(t), t**3], axis=1)
    ref = cascade.JointReference(t, lengths, np.ones_like(lengths), np.ones(201, bool),
                                 np.zeros((201, 6)))
    ell, rate, accel, T, status = ref.at(0.7)
    np.testing.assert_allclose(ell, [np.sin(0.7), 0.343], atol=1e-9)
    np.testing.assert_allclose(rate, [np.cos(0.7), 3 * 0.49], atol=1e-6)
    np.testing.assert_allclose(accel, [-np.sin(0.7), 6 * 0.7], atol=1e-3)
    ell, rate, accel, _, _ = ref.at(5.0)
    np.testing.assert_allclose(ell, [np.sin(2.0), 8.0], atol=1e-9)
    assert not rate.any() and not accel.any() and status == cascade.OK


@pytest.mark.parametrize("overrides, field", [
    ("{plant: {model: rigid}}", "controller.kind"),
    ("{controller: {period: 0.0}}", "controller.period"),
    ("{sensors: {encoders: {period: 0.002}}}", "sensors.encoders.period"),
    ("{estimator: {period: 0.0005}}", "estimator.period"),
    ("{controller: {cascade: {inner_bandwidth: -1}}}", "controller.cascade.inner_bandwidth"),
    ("{controller: {cascade: {outer_ki: .nan}}}", "controller.cascade.outer_ki"),
])
def test_bad_cascade_settings_are_one_line(overrides, field):
    with pytest.raises(InputError, match=field.replace(".", r"\.")):
        _scenario(overrides)


def test_certified_linear_loop_predicts_the_nonlinear_one():
    """The cascade's (Φ, Γ, K) on the true state against Drake's simulation of the nonlinear
    loop from a 10 µm, 10 µrad offset: the same response over 0.3 s to 2 % of its size."""
    s = _scenario("{estimator: {source: true_state}, simulator: {accuracy: 1.0e-9, "
                  "max_step_size: 0.0002}}")
    p = np.array([4.0, -2.0, 3.0])
    Phi, Gamma, K = cascade_loop(s, p)
    x0 = np.zeros(Phi.shape[0])
    x0[[0, 1, 2, 3, 5]] = [1e-5, -1e-5, 5e-6, 1e-5, -1e-5]
    t, X, _, message = regulate(s, p, x0[:36], 0.3)
    assert not message
    state = x0.copy()
    predicted = []
    for _ in range(len(t)):
        predicted.append(state[:6].copy())
        state = (Phi + Gamma @ K) @ state
    error = X[:, :6] - np.concatenate([p, np.zeros(3)])
    predicted = np.array(predicted)
    scale = np.abs(predicted).max()
    assert np.abs(error - predicted).max() <= 0.02 * scale


def test_certification_is_stable_with_margins_and_a_fast_inner_loop_is_not():
    s = _scenario()
    p = [15.0, 0.0, 3.0]
    verdict = certify_point(s, p)
    assert verdict["spectral_radius"] < 1.0 and verdict["gain_margin"] >= 2.0
    assert verdict["delay_margin_samples"] >= 3
    fast = _scenario("{controller: {cascade: {inner_bandwidth: 250, observer_bandwidth: 300}}}")
    assert certify_point(fast, p)["spectral_radius"] > 1.0


def test_nonlinear_runs_agree_with_the_cascades_linear_verdicts():
    stable = nonlinear_check(_scenario(), [15.0, 0.0, 3.0], duration=1.0)
    unstable = nonlinear_check(_scenario(
        "{controller: {cascade: {inner_bandwidth: 250, observer_bandwidth: 300}}}"),
        [15.0, 0.0, 3.0], duration=1.0)
    assert stable.verdict == "settles" and unstable.verdict == "diverges"


def test_cascade_tracks_the_circle_on_elastic_cables():
    s = _scenario("{plant: {model: elastic}, estimator: {source: true_state}, "
                  "allocator: {t_min: 100}}", duration=2.0)
    result = simulate(s)
    assert not result.partial
    assert result.summary()["peak_error"] < 5e-6
    assert result.applied_tensions.min() >= s.allocator.t_min - 1.0


def test_cascade_tracks_the_circle_on_sagging_cables_with_measured_feedback():
    """Encoders read one period late: without the observer's one-period prediction the error
    reaches 0.28 mm in these 3 s (measured), with it 0.03 mm."""
    s = _scenario("{controller: {cascade: {outer_kp: 0.0, outer_ki: 0.0}}}", duration=3.0)
    result = simulate(s)
    summary = result.summary()
    assert not result.partial and summary["status_counts"]["infeasible"] == 0
    assert summary["peak_error"] < 0.1e-3
    estimate = result.signals["estimated_state"][:, :3]
    assert np.abs(estimate - result.position).max() < 20e-6
    assert s.allocator.t_min - 50.0 <= result.applied_tensions.min()
    assert result.applied_tensions.max() <= s.allocator.t_max


def _random_reference(rng, n, m=12, t_end=2.0):
    t = np.linspace(0.0, t_end, n)
    return cascade.JointReference(t, 30.0 + rng.normal(size=(n, m)),
                                  rng.uniform(500.0, 900.0, (n, m)), rng.uniform(size=n) > 0.1,
                                  rng.normal(size=(n, 6)), rng.normal(size=(n, m)))


def test_compiled_setpoints_are_the_references_own_values():
    """`cascade_kernels.setpoints` against `JointReference.at`, `pulley_tensions` and `wrench`
    inside, at every break, beyond both ends and for a held point: the same numbers (Drake's
    coefficients evaluated as Drake does; 1e-12 allows a different C library)."""
    rng = np.random.default_rng(11)
    constants = np.zeros(len(cascade_kernels.CONSTANTS))
    constants[cascade_kernels.OK_CODE:] = [cascade.OK, cascade.INFEASIBLE, 2.0, 3.0]
    for reference in (_random_reference(rng, 101), _random_reference(rng, 3),
                      _random_reference(rng, 1)):
        out = np.empty(5 * reference.num_cables + 6)
        times = np.concatenate([rng.uniform(-0.5, 2.5, 300), reference.times, [-0.0, 2.0]])
        for t in times:
            status = cascade_kernels.setpoints(t, *reference.tables(), constants, out)
            ell, rate, accel, winch, expected_status = reference.at(t)
            expected = np.concatenate([ell, rate, accel, winch, reference.pulley_tensions(t),
                                       reference.wrench(t)])
            np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12)
            assert status == expected_status


def _cascade(measured, outer=True, rng=None):
    s = _scenario()
    gains = cascade.CascadeGains(inner_bandwidth=50.0, outer_kp=0.5 if outer else 0.0,
                                 outer_kv=0.1 if outer else 0.0, outer_ki=0.5 if outer else 0.0,
                                 observer_bandwidth=600.0)
    reference = _random_reference(rng, 51)
    return CascadeController(s.geometry, reference, gains, 30.0 + rng.normal(size=12), 0.1, 0.2,
                             0.001, 101.9, (0.01, -0.02, 0.05), measured)


def _run_cascade(controller, inputs, monkeypatch, compiled, t_end=0.0074):
    monkeypatch.setattr(cascade_controller, "ENABLED", compiled)
    context = controller.CreateDefaultContext()
    for name, value in inputs.items():
        controller.GetInputPort(name).FixValue(context, value)
    context.SetTime(0.3)
    simulator = Simulator(controller, context)
    simulator.Initialize()
    simulator.AdvanceTo(0.3 + t_end)
    return context.get_discrete_state(0).CopyToVector()


@pytest.mark.parametrize("measured, outer", [(True, True), (False, True), (True, False)])
def test_compiled_cascade_update_is_the_numpy_update(measured, outer, monkeypatch):
    """Seven periods of `CascadeController` from its initialisation, the compiled update
    (`cascade_kernels.cascade_step`) against the numpy one: the held torques, set-points,
    wrenches, status, integral and reel observer agree to round-off."""
    rng = np.random.default_rng(5)
    controller = _cascade(measured, outer, rng)
    feedback = ("measured_lengths", 30.0 + rng.normal(size=12)) if measured else (
        "reel_state", rng.normal(size=24))
    inputs = {"desired_position": [2.0, -1.0, 3.0], "desired_velocity": rng.normal(size=3),
              "desired_acceleration": rng.normal(size=3),
              "ee_state": np.concatenate([[2.001, -0.999, 3.002], 0.01 * rng.normal(size=9)]),
              feedback[0]: feedback[1]}
    compiled = _run_cascade(controller, inputs, monkeypatch, True)
    reference = _run_cascade(controller, inputs, monkeypatch, False)
    assert np.abs(reference[:12]).max() > 1.0           # torques of the reels, N·m
    np.testing.assert_allclose(compiled, reference, rtol=1e-12, atol=1e-9)


def test_compiled_cascade_update_names_a_non_finite_input(monkeypatch):
    rng = np.random.default_rng(6)
    controller = _cascade(True, True, rng)
    inputs = {"desired_position": [2.0, -1.0, 3.0], "desired_velocity": [0.0, np.nan, 0.0],
              "desired_acceleration": np.zeros(3), "ee_state": np.zeros(12),
              "measured_lengths": np.full(12, 30.0)}
    with pytest.raises(InputError, match="desired_velocity"):
        _run_cascade(controller, inputs, monkeypatch, True)


def test_the_estimator_solves_once_per_reading_and_the_compiled_loop_is_the_numpy_loop(
        monkeypatch):
    """0.1 s of the realistic loop: the forward kinematics with sag runs once per reading of
    the estimator's encoders (its balance wrench held with them), and the compiled cascade and
    observer follow the numpy ones (1e-9 m, 1e-6 N)."""
    s = _scenario(duration=0.1)
    solves = []
    solve = state_estimator.sagging_forward_kinematics
    monkeypatch.setattr(state_estimator, "sagging_forward_kinematics",
                        lambda *args, **kwargs: solves.append(1) or solve(*args, **kwargs))
    compiled = simulate(s)
    assert 0.1 / s.estimator.period <= len(solves) <= 0.1 / s.estimator.period + 2
    for module in (cascade_controller, state_estimator):
        monkeypatch.setattr(module, "ENABLED", False)
    reference = simulate(s)
    assert not compiled.partial and not reference.partial
    np.testing.assert_allclose(compiled.position, reference.position, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(compiled.applied_tensions, reference.applied_tensions, rtol=0.0,
                               atol=1e-6)
