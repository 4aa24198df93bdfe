"""ElasticCablePlant: statics, unilateral cables, reels, and its structural modes against an
independent stiffness matrix."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from c4drake.model.cables import cable_damping, wire_rope_axial_stiffness
from c4drake.model.geometry import C4Geometry
from c4drake.model.tensions import TensionQP
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.scenario import CableConfig, load_scenario
from c4drake.studies import linearization as an
from c4drake.systems.cable_plant import ElasticCablePlant

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
EA = CableConfig().axial_stiffness()
REEL_R, REEL_J = 0.1, 0.2


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def stiffness_matrix(geometry, p, tensions, axial_stiffness=None):
    """K = −∂W/∂(δp, δφ) of the cables at P = p, orientation 0, tensions T (6 × 6), per cable
    K_k = k_k j_k j_kᵀ + (T_k/L_k) [P_k E_k ; [r_k]× P_k E_k] − T_k [0 0 ; 0 [u_k]×[r_k]×],
    j_k = [u_k ; r_k × u_k], P_k = I − u_k u_kᵀ, E_k = [I, −[r_k]×] (the attachment point's
    displacement), k_k = EA / ℓ_k with ℓ_k = L_k EA / (EA + T_k) the unstretched length;
    `axial_stiffness` None: inextensible cables at fixed tension (geometric stiffness only)."""
    K = np.zeros((6, 6))
    for a, r, T in zip(geometry.anchor_points(), geometry.body_points(), tensions):
        d = a - (p + r)
        L = np.linalg.norm(d)
        u = d / L
        j = np.concatenate([u, np.cross(r, u)])
        P = np.eye(3) - np.outer(u, u)
        E = np.hstack([np.eye(3), -skew(r)])
        if axial_stiffness is not None:
            K += axial_stiffness / (L * axial_stiffness / (axial_stiffness + T)) * np.outer(j, j)
        K += T / L * np.vstack([P @ E, skew(r) @ P @ E])
        K[3:, 3:] -= T * skew(u) @ skew(r)
    return K


def mass_matrix(mass, moments):
    return np.diag(np.concatenate([np.full(3, mass), moments]))


def plant_at(geometry, p, tensions, damping_ratio=0.02):
    lengths = geometry.cable_lengths(p)
    plant = ElasticCablePlant(geometry, PAPER_MASS, np.full(3, PAPER_MASS / 6.0), lengths,
                              reel_radius=REEL_R, axial_stiffness=EA,
                              damping=cable_damping(EA, lengths, PAPER_MASS, damping_ratio),
                              reel_inertia=REEL_J)
    context = plant.CreateDefaultContext()
    plant.get_command_input_port().FixValue(context, REEL_R * tensions)
    plant.SetStaticEquilibrium(context, p, tensions)
    return plant, context


def qp_tensions(geometry, p, t_min=100.0):
    return TensionQP(t_min, 10_000.0).solve(geometry.jacobian(p), required_wrench(PAPER_MASS))


def test_default_cable():
    """8 mm rope, E f π d²/4 = 100 GPa · 0.58 · 50.3 mm² ≈ 2.92 MN."""
    assert EA == pytest.approx(wire_rope_axial_stiffness(0.008, 100e9, 0.58), rel=1e-15)
    assert EA == pytest.approx(2.9154e6, rel=1e-4)


def test_static_equilibrium_carries_the_allocated_tensions():
    geometry = C4Geometry()
    p = np.array([10.0, -5.0, 12.0])
    tensions = qp_tensions(geometry, p).tensions
    plant, context = plant_at(geometry, p, tensions)
    np.testing.assert_allclose(plant.GetOutputPort("applied_tensions").Eval(context), tensions,
                               rtol=1e-9)
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    assert np.abs(xdot).max() <= 1e-8
    # the reels pay in the stretch T ℓ / EA: θ = (ℓ0 − ℓ) / r with ℓ0 the geometric lengths
    stretch = geometry.cable_lengths(p) * tensions / (EA + tensions)
    x = context.get_continuous_state_vector().CopyToVector()
    np.testing.assert_allclose(x[12:24] * REEL_R, stretch, rtol=1e-9)


def test_cables_do_not_push_and_reels_obey_their_torque():
    geometry = C4Geometry()
    p = np.array([0.0, 0.0, 10.0])
    tensions = qp_tensions(geometry, p).tensions
    plant, context = plant_at(geometry, p, tensions)
    x = context.get_continuous_state_vector().CopyToVector()
    x[12] -= 0.5 / REEL_R          # cable 1a paid out by 0.5 m: slack
    x[13] += 1e-3 / REEL_R         # cable 1b wound in by 1 mm: ΔT = EA Δℓ / ℓ (to first order)
    context.SetContinuousState(x)
    T = plant.GetOutputPort("applied_tensions").Eval(context)
    assert T[0] == 0.0 and plant.GetOutputPort("slack").Eval(context)[0] == 1.0
    free = plant.cable.unstretched_lengths[1] - REEL_R * x[13]
    assert T[1] == pytest.approx(EA * (geometry.cable_lengths(p)[1] - free) / free, rel=1e-12)
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_allclose(xdot[24:36], (REEL_R * tensions - REEL_R * T) / REEL_J,
                               rtol=1e-9, atol=1e-9)
    J = geometry.jacobian(p)
    accel = (J @ T + np.r_[0, 0, -PAPER_MASS * 9.81, 0, 0, 0])[:3] / PAPER_MASS
    np.testing.assert_allclose(xdot[6:9], accel, rtol=1e-9, atol=1e-9)


def test_autodiff_derivatives_match_finite_differences():
    geometry = C4Geometry()
    p = np.array([5.0, 8.0, 20.0])
    tensions = qp_tensions(geometry, p).tensions
    plant, context = plant_at(geometry, p, tensions)
    x0 = context.get_continuous_state_vector().CopyToVector()
    x0[6:12] = [0.1, -0.2, 0.05, 0.01, 0.02, -0.01]
    x0[24:] = 0.01
    ad = plant.ToAutoDiffXd()
    ad_context = ad.CreateDefaultContext()
    ad.get_command_input_port().FixValue(ad_context, REEL_R * tensions)
    ad_context.SetContinuousState(InitializeAutoDiff(x0)[:, 0])
    A = ExtractGradient(ad.EvalTimeDerivatives(ad_context).CopyToVector())

    def f(x):
        context.SetContinuousState(x)
        return plant.EvalTimeDerivatives(context).CopyToVector()

    h = 1e-6 * np.maximum(1.0, np.abs(x0))
    A_fd = np.column_stack([(f(x0 + h[i] * e) - f(x0 - h[i] * e)) / (2 * h[i])
                            for i, e in enumerate(np.eye(len(x0)))])
    assert np.abs(A - A_fd).max() <= 1e-6 * np.abs(A).max()


@pytest.mark.parametrize("name, position", [("paper_circle", [15.0, 0.0, 3.0]),
                                            ("paper_circle_h15_z18", [0.0, 10.0, 18.0]),
                                            ("paper_circle_h30_z33", [-7.0, -7.0, 33.0])])
def test_structural_modes_match_the_stiffness_matrix(name, position):
    """Reels locked: ω² = eig(M⁻¹ K) with K = J diag(EA/ℓ) Jᵀ + geometric stiffness, from the
    linearisation of the open-loop plant at the static equilibrium, to 1e-4 relative."""
    s = load_scenario(DIAGRAMS / f"{name}.yaml")
    s = dataclasses.replace(s, plant=dataclasses.replace(s.plant, model="elastic"),
                            allocator=dataclasses.replace(s.allocator, t_min=100.0))
    point = an.OperatingPoint(s, position)
    p = np.asarray(position, dtype=float)
    plant = point.regulator.plant
    tensions = plant.GetOutputPort("applied_tensions").Eval(
        plant.GetMyContextFromRoot(point.context))
    np.testing.assert_allclose(tensions, point.u / s.plant.reel_radius, rtol=1e-9)
    K = stiffness_matrix(s.geometry, p, tensions, EA)
    M = mass_matrix(s.plant.mass, s.plant.inertia_moments(1.0))
    expected = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real))
    np.testing.assert_allclose(an.structural_frequencies(point), expected, rtol=1e-4)
    # the rigid plant at the same tensions has only the geometric part
    rigid = an.OperatingPoint(dataclasses.replace(s, plant=dataclasses.replace(
        s.plant, model="rigid")), position)
    K_geo = stiffness_matrix(s.geometry, p, tensions)
    np.testing.assert_allclose(rigid.plant.A()[6:12, 0:6], -np.linalg.solve(M, K_geo),
                               rtol=1e-6, atol=1e-9 * np.abs(K_geo).max() / s.plant.mass)
