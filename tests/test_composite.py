"""The composite (singular-perturbation) controller (`c4drake.control.composite`,
`CompositeController`, `controller.kind: composite`): the law against finite differences and the
fast mode's damping, the system on float and AutoDiffXd, the scenario's checks, the certified
stability where computed torque is unstable, and tracking on the elastic plant."""

import dataclasses

import numpy as np
import pytest

from c4drake.control import composite
from c4drake.errors import InputError
from c4drake.model.geometry import C4Geometry
from c4drake.model.rigid_body import rotation_matrix
from c4drake.scenario import load_scenario
from c4drake.studies import certify as cert

RAMP = "diagrams/paper_circle_ramp_in.yaml"
SHIPPED = "diagrams/composite_circle_elastic.yaml"
ELASTIC = ("{plant: {model: elastic}, allocator: {t_min: 100}, controller: {period: 0.001, "
           "kind: %s, omega_n: %g}}")
#: One point per paper layer: ((h, z), position).
POINTS = [((0.0, 3.0), [5.0, 3.0, 3.0]), ((15.0, 18.0), [-15.0, 10.0, 18.0]),
          ((30.0, 33.0), [12.0, -12.0, 33.0])]


def _state(p, rpy, v, omega):
    return np.concatenate([p, rpy, v, omega])


def test_stretch_and_length_rates_match_finite_differences():
    geometry = C4Geometry()
    anchors, body = geometry.anchor_points(), geometry.body_points()
    p, rpy = np.array([4.0, -3.0, 5.0]), np.array([0.02, -0.01, 0.03])
    v, omega = np.array([0.5, -0.2, 0.3]), np.array([0.01, 0.02, -0.015])
    a, alpha = np.array([0.3, 0.1, -0.2]), np.array([0.002, -0.001, 0.003])
    R = rotation_matrix(rpy)
    unit, L, arms, velocity = composite.attachment_kinematics(anchors, body,
                                                              _state(p, rpy, v, omega), R)

    def lengths(t):
        # R(t) = exp([ω t + α t²/2]×) R: Ṙ = [ω]× R, R̈ = ([α]× + [ω]×²) R at t = 0
        phi = omega * t + 0.5 * alpha * t * t
        angle = np.linalg.norm(phi)
        K = np.zeros((3, 3)) if angle == 0.0 else np.cross(np.eye(3), phi / angle)
        Rt = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
        return geometry.cable_lengths(p + v * t + 0.5 * a * t * t, Rt @ R)

    h = 1e-4
    L_dot = (lengths(h) - lengths(-h)) / (2 * h)
    L_ddot = (lengths(h) - 2 * lengths(0.0) + lengths(-h)) / h**2
    reel_rates = np.linspace(-0.5, 0.5, 12)
    assert np.allclose(composite.stretch_rates(unit, velocity, reel_rates, 0.1),
                       L_dot + 0.1 * reel_rates, atol=1e-7)
    assert np.allclose(composite.length_accelerations(unit, L, arms, velocity, omega, a, alpha),
                       L_ddot, atol=1e-5)


@pytest.mark.parametrize("zeta_f", [0.3, 1.0, 2.0])
def test_the_fast_gain_gives_the_reel_on_its_cable_the_damping_ratio(zeta_f):
    EA, J, r, ell = 2.9e6, 0.2, 0.1, np.array([12.0, 55.0])
    k_f = composite.fast_damping_gains(EA, ell, J, zeta_f)
    for k, gain in zip(EA / ell, k_f):
        # J δ̈ + r k_f δ̇ + r² k δ = 0 with the end-effector held (module docstring)
        poles = np.roots([J, r * gain, r * r * k])
        omega = np.sqrt(np.prod(np.abs(poles)))
        assert -poles.real.sum() / 2 == pytest.approx(zeta_f * omega, rel=1e-6)
        assert omega == pytest.approx(r * np.sqrt(k / J), rel=1e-12)


def test_the_reel_feedforward_drives_the_rigid_model_along_the_command():
    """On rigid cables θ̈ = −L̈ / r, so J_r θ̈ = τ − r T needs τ − r T = −(J_r / r) L̈."""
    geometry = C4Geometry()
    x = _state([2.0, 1.0, 4.0], np.zeros(3), [0.4, 0.0, -0.1], np.zeros(3))
    command = np.array([0.5, -0.3, 0.2, 0.0, 0.0, 0.0])
    args = (geometry.anchor_points(), geometry.body_points(), x, np.eye(3), command)
    unit, L, arms, velocity = composite.attachment_kinematics(*args[:4])
    rates = (unit * velocity).sum(axis=1) / 0.1     # rigid cables: δ̇ = L̇ + r θ̇ = 0
    torques = composite.composite_reel_torques(*args, rates, 0.1, 0.2, 2.9e6, 1.0)
    L_ddot = composite.length_accelerations(unit, L, arms, velocity, np.zeros(3), command[:3],
                                            command[3:])
    assert np.allclose(torques, -0.2 / 0.1 * L_ddot, rtol=1e-12, atol=1e-9)
    assert np.allclose(composite.composite_reel_torques(*args, rates, 0.1, 0.2, 2.9e6, 1.0,
                                                        reel_feedforward=False), 0.0,
                       atol=1e-9)


def _fixed(controller, context, x, reel_state):
    p = x[:3]
    for name, value in (("desired_position", p + 0.01), ("desired_velocity", np.zeros(3)),
                        ("desired_acceleration", np.zeros(3)), ("ee_state", x),
                        ("reel_state", reel_state)):
        controller.GetInputPort(name).FixValue(context, value)


def test_controller_is_computed_torque_plus_the_fast_term_on_float_and_autodiff():
    from pydrake.systems.primitives import Linearize

    from c4drake.build import make_controller
    from c4drake.control.control_law import computed_torque

    scenario = load_scenario(SHIPPED)
    controller = make_controller(scenario)
    context = controller.CreateDefaultContext()
    x = _state([5.0, 3.0, 3.0], [0.01, 0.0, -0.02], [0.1, 0.2, 0.0], [0.0, 0.01, 0.0])
    reel = np.concatenate([np.zeros(12), np.linspace(-1.0, 1.0, 12)])
    _fixed(controller, context, x, reel)
    kp, kv = scenario.controller.gains().diagonals()
    mass, inertia, cg = scenario.controller.model.resolve(scenario.plant, 1.0)
    w = controller.GetOutputPort("desired_wrench").Eval(context)
    assert np.allclose(w, computed_torque(x, x[:3] + 0.01, np.zeros(3), np.zeros(3), kp, kv,
                                          mass, inertia, cg), rtol=1e-12)
    ad = controller.ToAutoDiffXd()
    ad_context = ad.CreateDefaultContext()
    _fixed(ad, ad_context, x, reel)
    for port in ("desired_wrench", "reel_torques"):
        value = [v.value() for v in ad.GetOutputPort(port).Eval(ad_context)]
        assert np.allclose(value, controller.GetOutputPort(port).Eval(context), rtol=1e-12)
    # ∂τ_f/∂θ̇ = −k_f r on the diagonal (Drake's Linearize), nothing on the reel angles
    D = Linearize(controller, context, controller.GetInputPort("reel_state").get_index(),
                  controller.GetOutputPort("reel_torques").get_index()).D()
    rope = scenario.plant.cable
    lengths = scenario.geometry.cable_lengths(x[:3], rotation_matrix(x[3:6]))
    k_f = composite.fast_damping_gains(rope.axial_stiffness(), lengths, rope.reel_inertia,
                                       scenario.controller.composite.fast_damping)
    assert np.allclose(D[:, 12:], np.diag(-0.1 * k_f), rtol=1e-12)
    assert np.allclose(D[:, :12], 0.0)


@pytest.mark.parametrize("override, message", [
    ("{controller: {kind: composite}}",
     "controller.kind = 'composite': needs cables on reels, plant.model one of "
     "['elastic', 'catenary'] (got 'rigid')"),
    ("{plant: {model: elastic}, controller: {kind: composite, composite: {fast_damping: -1}}}",
     "controller.composite.fast_damping = -1"),
])
def test_scenario_refuses_a_composite_it_cannot_run_in_one_line(override, message):
    with pytest.raises(InputError) as error:
        load_scenario(RAMP, override).validate()
    assert message in str(error.value) and "\n" not in str(error.value)


def test_simulate_command_refuses_composite_on_the_rigid_plant(tmp_path, capsys):
    from c4drake.cli import main

    assert main(["simulate", RAMP, "--set", "{controller: {kind: composite}}", "--out",
                 str(tmp_path / "x")]) == 2
    error = capsys.readouterr().err.strip()
    assert "controller.kind = 'composite'" in error and len(error.splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_composite_is_stable_where_computed_torque_is_not_at_one_point_per_layer():
    """ω_n = 20 rad/s sampled at 1 kHz on the elastic plant: computed torque unstable at every
    point (ρ 1.0074–1.0093 measured), composite stable (ρ 0.9885–0.9895, gain margin
    3.60–3.96, delay margin 6–8 samples)."""
    for (h, _), p in POINTS:
        ct = cert.layer_scenario(load_scenario(RAMP, ELASTIC % ("computed_torque", 20)), h)
        both = cert.layer_scenario(load_scenario(RAMP, ELASTIC % ("composite", 20)), h)
        assert cert.certify_point(ct, p)["spectral_radius"] > 1.005
        good = cert.certify_point(both, p)
        assert good["spectral_radius"] < 0.995
        assert good["gain_margin"] >= 3.0 and good["delay_margin_samples"] >= 4
        assert good["delay_checked"]


def test_shipped_composite_keeps_6_db_and_6_samples_at_its_least_robust_point():
    """`composite_circle_elastic.yaml` (ω_n = 15, ζ_f = 0.5): at (18, −24, 3) m, the smallest
    gain margin of its certification over the paper's layers (s* ≥ 50 N), 2.97 and 6 samples
    measured; computed torque at the same ω_n is unstable there."""
    p = [18.0, -24.0, 3.0]
    shipped = cert.certify_point(load_scenario(SHIPPED), p)
    assert shipped["spectral_radius"] < 0.996
    assert shipped["gain_margin"] >= 2.0 and shipped["delay_margin_samples"] >= 5
    ct = load_scenario(SHIPPED, "{controller: {kind: computed_torque}}")
    assert cert.certify_point(ct, p)["spectral_radius"] > 1.0


def test_each_part_alone_is_not_enough():
    """ω_n = 20 at (5, 3, 3) m (notebook 03, "4b"): computed torque ρ = 1.0074, with the reel feed-forward
    only (ζ_f = 0) 1.0138, with the fast term only 0.99596, both 0.98909 — so the certified K
    carries both reel-torque terms."""
    def rho(override):
        scenario = load_scenario(RAMP, "{plant: {model: elastic}, allocator: {t_min: 100}, "
                                 "controller: {period: 0.001, kind: composite, omega_n: 20, "
                                 f"composite: {override}}}}}")
        return cert.certify_point(scenario, POINTS[0][1])["spectral_radius"]

    plain = cert.certify_point(load_scenario(RAMP, ELASTIC % ("computed_torque", 20)),
                               POINTS[0][1])["spectral_radius"]
    feedforward_only = rho("{fast_damping: 0}")
    fast_only = rho("{reel_feedforward: false}")
    both = rho("{}")
    assert feedforward_only > plain + 0.003 > 1.0
    assert both < fast_only - 0.003 < 1.0


def test_nonlinear_run_agrees_with_the_linear_verdict():
    good = load_scenario(RAMP, ELASTIC % ("composite", 20))
    settled = cert.nonlinear_check(good, POINTS[0][1], duration=0.4)
    assert settled.verdict == "settles"
    assert settled.final_peak_error < 0.1 * settled.initial_error
    bad = load_scenario(RAMP, ELASTIC % ("computed_torque", 20))
    assert cert.nonlinear_check(bad, POINTS[0][1], duration=0.4).verdict == "diverges"


def test_short_tracking_run_on_the_elastic_plant():
    from c4drake.run.simulation import simulate

    scenario = load_scenario(SHIPPED)
    scenario = dataclasses.replace(scenario, duration=3.0, trajectory=dataclasses.replace(
        scenario.trajectory, ramp_time=1.5))
    result = simulate(scenario)
    summary = result.summary()
    assert not result.partial
    assert summary["peak_error_tracking"] < 5e-4          # 0.094 mm measured
    assert summary["min_tension"] >= 99.0 and summary["num_slack_events"] == 0


def test_the_fast_term_uses_the_controllers_model_of_the_reels():
    """`controller.model.reel_inertia` 4× the plant's: k_f = 2 ζ_f √(J_r EA / ℓ) doubles."""
    from pydrake.systems.primitives import Linearize

    from c4drake.build import make_controller

    def rate_block(override=None):
        controller = make_controller(load_scenario(SHIPPED, override))
        context = controller.CreateDefaultContext()
        _fixed(controller, context, _state([5.0, 3.0, 3.0], np.zeros(3), np.zeros(3),
                                           np.zeros(3)), np.zeros(24))
        return Linearize(controller, context, controller.GetInputPort("reel_state").get_index(),
                         controller.GetOutputPort("reel_torques").get_index()).D()[:, 12:]

    plant = load_scenario(SHIPPED).plant.cable.reel_inertia
    assert np.allclose(rate_block(f"{{controller: {{model: {{reel_inertia: {4 * plant}}}}}}}"),
                       2.0 * rate_block(), rtol=1e-12)
