"""C4CablePlant against Drake's MultibodyPlant, finite differences and its own variants."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import RotationalInertia, SpatialInertia

from c4drake.errors import InputError
from c4drake.model.geometry import C4Geometry
from c4drake.model.wrench import PAPER_MASS
from c4drake.systems.cable_plant import C4CablePlant, ElasticCablePlant

GEOMETRY = C4Geometry()
MASS = PAPER_MASS
CUBE_INERTIA = [MASS / 6.0] * 3
# A full (non-principal) inertia about the CG and an offset CG (sloshing concrete, eq. 2).
_Q = RollPitchYaw(0.3, -0.2, 0.5).ToRotationMatrix().matrix()
FULL_INERTIA = _Q @ np.diag([14.0, 17.0, 21.0]) @ _Q.T
CG_OFFSET = np.array([0.05, -0.08, -0.12])


def random_state(rng):
    p = np.array([rng.uniform(-15, 15), rng.uniform(-15, 15), rng.uniform(2, 40)])
    return np.concatenate([p, rng.uniform(-0.6, 0.6, 3), rng.uniform(-2, 2, 3),
                           rng.uniform(-2, 2, 3)])


def plant_derivatives(plant, x, command, external_wrench=None, heights=None):
    context = plant.CreateDefaultContext()
    context.SetContinuousState(x)
    plant.get_input_port(0).FixValue(context, command)
    if external_wrench is not None:
        plant.GetInputPort("external_wrench").FixValue(context, external_wrench)
    if heights is not None:
        plant.GetInputPort("lower_pulley_heights").FixValue(context, heights)
    return plant.EvalTimeDerivatives(context).CopyToVector()


def multibody_accelerations(x, tensions, inertia, cg_offset, external_wrench):
    """(a_P, α) of a free MultibodyPlant body with the cable forces applied at the attachments."""
    mbp = MultibodyPlant(0.0)
    I = RotationalInertia(inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1],
                          inertia[0, 2], inertia[1, 2])
    body = mbp.AddRigidBody("end_effector", SpatialInertia.MakeFromCentralInertia(
        MASS, np.asarray(cg_offset, dtype=float), I))
    mbp.Finalize()
    context = mbp.CreateDefaultContext()
    p, R = x[:3], RollPitchYaw(x[3:6]).ToRotationMatrix()
    mbp.SetFreeBodyPose(context, body, RigidTransform(R, p))
    mbp.SetFreeBodySpatialVelocity(context, body, SpatialVelocity(w=x[9:12], v=x[6:9]))
    forces = []
    for anchor, b, t in zip(GEOMETRY.anchor_points(), GEOMETRY.body_points(), tensions):
        cable = anchor - (p + R.matrix() @ b)
        force = ExternallyAppliedSpatialForce()
        force.body_index = body.index()
        force.p_BoBq_B = b
        force.F_Bq_W = SpatialForce(tau=np.zeros(3), f=max(t, 0.0) * cable / np.linalg.norm(cable))
        forces.append(force)
    disturbance = ExternallyAppliedSpatialForce()
    disturbance.body_index = body.index()
    disturbance.p_BoBq_B = np.zeros(3)
    disturbance.F_Bq_W = SpatialForce(tau=external_wrench[3:], f=external_wrench[:3])
    forces.append(disturbance)
    mbp.get_applied_spatial_force_input_port().FixValue(context, forces)
    A = mbp.EvalBodySpatialAccelerationInWorld(context, body)
    return A.translational(), A.rotational()


@pytest.mark.parametrize("inertia, cg_offset, with_wrench", [
    (np.diag(CUBE_INERTIA), np.zeros(3), False),
    (FULL_INERTIA, np.zeros(3), False),
    (FULL_INERTIA, CG_OFFSET, False),
    (FULL_INERTIA, CG_OFFSET, True),
])
def test_accelerations_match_multibody_plant(inertia, cg_offset, with_wrench):
    rng = np.random.default_rng(7)
    plant = C4CablePlant(GEOMETRY, MASS, inertia, cg_offset=cg_offset, actuation="tensions")
    for _ in range(5):
        x = random_state(rng)
        tensions = rng.uniform(-500, 5000, 12)
        wrench = (rng.uniform(-300, 300, 6) if with_wrench else np.zeros(6))
        xdot = plant_derivatives(plant, x, tensions, wrench)
        a, alpha = multibody_accelerations(x, tensions, inertia, cg_offset, wrench)
        np.testing.assert_allclose(xdot[6:9], a, rtol=0, atol=1e-9)
        np.testing.assert_allclose(xdot[9:12], alpha, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(xdot[:3], x[6:9])
        rpy_dot = RollPitchYaw(x[3:6]).CalcRpyDtFromAngularVelocityInParent(x[9:12])
        np.testing.assert_allclose(xdot[3:6], rpy_dot, rtol=0, atol=1e-14)


def test_zero_offset_reduces_to_paper_eq_9():
    # Translation only, ω = 0, CG at P: m ẍ = J T + m g and I ω̇ = rows 4–6 of J T (eq. 9).
    plant = C4CablePlant(GEOMETRY, MASS, FULL_INERTIA, actuation="tensions")
    x = np.r_[2.0, -3.0, 6.0, np.zeros(9)]
    tensions = np.linspace(200, 1400, 12)
    xdot = plant_derivatives(plant, x, tensions)
    wrench = GEOMETRY.jacobian(x[:3]) @ tensions
    np.testing.assert_allclose(MASS * xdot[6:9], wrench[:3] + MASS * np.array([0, 0, -9.81]),
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(FULL_INERTIA @ xdot[9:12], wrench[3:], rtol=0, atol=1e-9)


def test_a_cable_cannot_push():
    plant = C4CablePlant(GEOMETRY, MASS, FULL_INERTIA, cg_offset=CG_OFFSET, actuation="tensions")
    x = random_state(np.random.default_rng(3))
    commanded = np.array([800, -50, 900, 0, 700, 650, -1e4, 500, -3, 120, 80, 60], dtype=float)
    clipped = np.where(commanded > 0, commanded, 0.0)
    np.testing.assert_array_equal(plant_derivatives(plant, x, commanded),
                                  plant_derivatives(plant, x, clipped))
    context = plant.CreateDefaultContext()
    context.SetContinuousState(x)
    plant.get_input_port(0).FixValue(context, commanded)
    np.testing.assert_array_equal(plant.GetOutputPort("slack").Eval(context),
                                  (commanded <= 0).astype(float))
    np.testing.assert_array_equal(plant.GetOutputPort("applied_tensions").Eval(context), clipped)
    # Every cable slack: free fall, a = g and α = 0 with the CG at P.
    free = C4CablePlant(GEOMETRY, MASS, FULL_INERTIA, actuation="tensions")
    x[9:12] = 0.0
    xdot = plant_derivatives(free, x, -np.ones(12))
    np.testing.assert_allclose(xdot[6:12], [0, 0, -9.81, 0, 0, 0], rtol=0, atol=1e-12)


def test_torques_input_is_tension_times_reel_radius():
    r = 0.15
    tension_plant = C4CablePlant(GEOMETRY, MASS, FULL_INERTIA, cg_offset=CG_OFFSET, actuation="tensions")
    torque_plant = C4CablePlant(GEOMETRY, MASS, FULL_INERTIA, cg_offset=CG_OFFSET,
                                reel_radius=r, actuation="torques")
    assert torque_plant.get_input_port(0).get_name() == "actuator_torques"
    rng = np.random.default_rng(11)
    x = random_state(rng)
    tensions = rng.uniform(-200, 3000, 12)
    np.testing.assert_allclose(plant_derivatives(torque_plant, x, r * tensions),
                               plant_derivatives(tension_plant, x, tensions), rtol=1e-14,
                               atol=1e-12)


def test_cable_lengths_and_pulley_heights_port():
    rng = np.random.default_rng(5)
    heights = np.array([2.0, 8.0, 15.0, 30.0])
    moved = GEOMETRY.with_lower_pulley_heights(heights)
    fixed = C4CablePlant(moved, MASS, FULL_INERTIA, cg_offset=CG_OFFSET, actuation="tensions")
    ported = C4CablePlant(GEOMETRY, MASS, FULL_INERTIA, cg_offset=CG_OFFSET,
                          pulley_heights_port=True, actuation="tensions")
    x = random_state(rng)
    tensions = rng.uniform(0, 3000, 12)
    np.testing.assert_allclose(plant_derivatives(ported, x, tensions, heights=heights),
                               plant_derivatives(fixed, x, tensions), rtol=0, atol=1e-12)
    context = ported.CreateDefaultContext()
    context.SetContinuousState(x)
    ported.GetInputPort("lower_pulley_heights").FixValue(context, heights)
    R = RollPitchYaw(x[3:6]).ToRotationMatrix().matrix()
    expected = np.linalg.norm(moved.anchor_points() - (x[:3] + moved.body_points() @ R.T),
                              axis=1)
    np.testing.assert_allclose(ported.GetOutputPort("cable_lengths").Eval(context), expected,
                               rtol=0, atol=1e-12)


def test_ee_state_is_not_direct_feedthrough():
    plant = C4CablePlant(GEOMETRY, MASS, CUBE_INERTIA, pulley_heights_port=True, actuation="tensions")
    state = plant.GetOutputPort("ee_state").get_index()
    lengths = plant.GetOutputPort("cable_lengths").get_index()
    heights = plant.GetInputPort("lower_pulley_heights").get_index()
    for i in range(plant.num_input_ports()):
        assert not plant.HasDirectFeedthrough(i, state)
        assert plant.HasDirectFeedthrough(i, lengths) == (i == heights)
    x = np.r_[1.0, 2.0, 3.0, 0.1, 0.2, 0.3, np.arange(6.0)]
    context = plant.CreateDefaultContext()
    plant.SetState(context, x[:3], x[3:6], x[6:9], x[9:12])
    np.testing.assert_array_equal(plant.GetOutputPort("ee_state").Eval(context), x)
    plant.SetPosition(context, [4.0, 5.0, 6.0])
    np.testing.assert_array_equal(context.get_continuous_state_vector().CopyToVector(),
                                  np.r_[4.0, 5.0, 6.0, x[3:]])


def test_autodiff_derivatives_match_finite_differences():
    plant = C4CablePlant(GEOMETRY, MASS, FULL_INERTIA, cg_offset=CG_OFFSET, actuation="tensions")
    ad_plant = plant.ToAutoDiffXd()
    rng = np.random.default_rng(13)
    x = random_state(rng)
    tensions = rng.uniform(100, 3000, 12)
    wrench = rng.uniform(-100, 100, 6)
    context = ad_plant.CreateDefaultContext()
    context.SetContinuousState(InitializeAutoDiff(x).reshape(-1))
    ad_plant.get_input_port(0).FixValue(context, np.array([AutoDiffXd(t) for t in tensions]))
    ad_plant.GetInputPort("external_wrench").FixValue(
        context, np.array([AutoDiffXd(w) for w in wrench]))
    xdot = ad_plant.EvalTimeDerivatives(context).CopyToVector()
    np.testing.assert_allclose(ExtractValue(xdot).reshape(-1),
                               plant_derivatives(plant, x, tensions, wrench), rtol=0, atol=1e-12)
    gradient = ExtractGradient(xdot)
    h = 1e-6
    numeric = np.column_stack([
        (plant_derivatives(plant, x + h * e, tensions, wrench)
         - plant_derivatives(plant, x - h * e, tensions, wrench)) / (2 * h)
        for e in np.eye(12)])
    assert np.abs(gradient).max() > 1.0
    np.testing.assert_allclose(gradient, numeric, rtol=0, atol=1e-6)


@pytest.mark.parametrize("kwargs, field", [
    (dict(mass=-1.0), "mass"),
    (dict(inertia=[1.0, 1.0, 3.0]), "inertia"),
    (dict(inertia=[[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), "inertia"),
    (dict(cg_offset=[0.0, np.nan, 0.0]), "cg_offset"),
    (dict(reel_radius=0.0), "reel_radius"),
    (dict(actuation="current"), "actuation"),
    (dict(geometry="C4"), "geometry"),
])
def test_bad_arguments_raise_input_error(kwargs, field):
    arguments = dict(geometry=GEOMETRY, mass=MASS, inertia=CUBE_INERTIA)
    arguments.update(kwargs)
    with pytest.raises(InputError, match=field):
        C4CablePlant(**arguments)


def test_non_finite_tension_raises_input_error():
    plant = C4CablePlant(GEOMETRY, MASS, CUBE_INERTIA, actuation="tensions")
    x = np.r_[0.0, 0.0, 5.0, np.zeros(9)]
    with pytest.raises(InputError, match="cable_tensions"):
        plant_derivatives(plant, x, np.r_[np.nan, np.ones(11)])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_external_wrench_raises_input_error(bad):
    # The rigid plant's fast path and the elastic plant's generic one.
    x = np.r_[0.0, 0.0, 5.0, np.zeros(9)]
    elastic = ElasticCablePlant(GEOMETRY, MASS, CUBE_INERTIA,
                                GEOMETRY.cable_lengths(x[:3]))
    for plant, state in ((C4CablePlant(GEOMETRY, MASS, CUBE_INERTIA, actuation="tensions"), x),
                         (elastic, np.r_[x, np.zeros(24)])):
        with pytest.raises(InputError, match=r"^external_wrench = \[.*\]: must be finite"):
            plant_derivatives(plant, state, np.ones(12), np.r_[1e3, bad, np.zeros(4)])


def test_rigid_body_is_a_context_parameter(rng):
    """One plant with the end-effector's mass, inertia and CG set in its Context gives the
    derivatives of a plant built with them, float and AutoDiffXd alike (ideal and elastic)."""
    body = (1.2 * MASS, FULL_INERTIA * 1.3, CG_OFFSET)
    lengths = GEOMETRY.cable_lengths([2.0, 1.0, 20.0]) * 0.999
    for make in (lambda *b: C4CablePlant(GEOMETRY, *b, actuation="tensions"),
                 lambda *b: ElasticCablePlant(GEOMETRY, *b[:2], lengths, b[2])):
        default, built = make(MASS, FULL_INERTIA, np.zeros(3)), make(*body)
        for plant, reference in ((default, built), (default.ToAutoDiffXd(),
                                                    built.ToAutoDiffXd())):
            contexts = plant.CreateDefaultContext(), reference.CreateDefaultContext()
            x = np.concatenate([[2.0, 1.0, 20.0], 0.05 * rng.normal(size=3), rng.normal(size=6),
                                np.zeros(contexts[0].num_continuous_states() - 12)])
            command = rng.uniform(100.0, 300.0, 12)
            for system, context in zip((plant, reference), contexts):
                context.SetContinuousState(x)
                system.get_input_port(0).FixValue(context, command)
            before = plant.EvalTimeDerivatives(contexts[0]).CopyToVector().copy()
            plant.SetRigidBody(contexts[0], *body)
            after, expected = (s.EvalTimeDerivatives(c).CopyToVector()
                               for s, c in zip((plant, reference), contexts))
            if after.dtype == object:
                after, expected, before = (np.array([v.value() for v in a])
                                           for a in (after, expected, before))
            np.testing.assert_allclose(after, expected, rtol=1e-13, atol=1e-12)
            assert np.abs(after - before).max() > 1e-3
            mass, inertia, cg = plant.GetRigidBody(contexts[0])
            assert float(getattr(mass, "value", lambda: mass)()) == body[0]


def test_the_state_named_view_matches_the_slices(rng):
    """`EndEffectorState` names the plant's state entries in the order of the slices."""
    from c4drake.model.rigid_body import (ANGULAR_VELOCITY, ORIENTATION, POSITION, VELOCITY,
                                          EndEffectorState)

    x = rng.normal(size=12)
    view = EndEffectorState(x)
    assert [view.x, view.y, view.z] == x[POSITION].tolist()
    assert [view.roll, view.pitch, view.yaw] == x[ORIENTATION].tolist()
    assert [view.vx, view.vy, view.vz] == x[VELOCITY].tolist()
    assert [view.wx, view.wy, view.wz] == x[ANGULAR_VELOCITY].tolist()
