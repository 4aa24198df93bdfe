"""The cable-model interface: a model registered in one place reaches the scenario, the builder,
the plant and its linearisation; no model's cable pushes."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from c4drake.errors import InputError
from c4drake.model.cables import (CABLE_MODELS, CableModel, CatenaryWinchCable, ElasticCatenary,
                                  ElasticWinchCable, IdealCable, LumpedMassCable, cable_damping,
                                  register_cable_model)
from c4drake.model.geometry import C4Geometry, unit_vectors
from c4drake.model.lumped_mass import chain_accelerations
from c4drake.scenario import load_scenario
from c4drake.run.simulation import simulate
from c4drake.studies import linearization as an
from c4drake.systems.cable_plant import CablePlant
from c4drake.systems.lumped_mass_plant import LumpedMassPlant

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"


class CommandedTensions(CableModel):
    """The ideal cable written against the interface alone (no fast path): tension = command."""

    tensions_from_state = False

    @classmethod
    def from_scenario(cls, scenario, reference_position):
        return cls()

    def tensions(self, lengths, length_rates, cable_state, command):
        return np.maximum(command, 0.0)


@pytest.fixture
def registered():
    register_cable_model("commanded_tensions")(CommandedTensions)
    yield "commanded_tensions"
    del CABLE_MODELS["commanded_tensions"]


def test_a_registered_cable_model_runs_the_closed_loop(registered):
    """The new model through the generic path gives the ideal cable's run (its float fast path)
    to round-off, and linearises to the same poles."""
    base = load_scenario(DIAGRAMS / "paper_circle_ramp_in.yaml",
                         "{plant: {actuation: tensions}}", duration=3.0)
    new = dataclasses.replace(base, plant=dataclasses.replace(base.plant, model=registered))
    ideal, generic = simulate(base), simulate(new)
    assert type(CABLE_MODELS[registered].from_scenario(new, None)) is CommandedTensions
    np.testing.assert_allclose(generic.position, ideal.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(generic.tensions, ideal.tensions, rtol=1e-9, atol=1e-6)
    p = (10.0, 5.0, 3.0)
    np.testing.assert_allclose(np.sort_complex(an.closed_loop_poles(new, p)),
                               np.sort_complex(an.closed_loop_poles(base, p)), atol=1e-6)


def test_an_unregistered_model_is_one_clear_error():
    with pytest.raises(InputError, match="plant.model = 'string': must be one of rigid, elastic, "
                       "catenary, lumped_mass"):
        load_scenario(DIAGRAMS / "paper_circle.yaml", "{plant: {model: string}}")


def test_registration_is_once_per_name():
    with pytest.raises(ValueError, match="registered already"):
        register_cable_model("rigid")(IdealCable)
    assert CABLE_MODELS["rigid"] is IdealCable and IdealCable.name == "rigid"


# --- no cable pushes (issue 26, item 7) ------------------------------------------------------

GEOMETRY = C4Geometry(lower_pulley_heights=[3.0] * 4)
POSE = np.array([15.0, 0.0, 5.0])
MASS, EA, W = 101.9, 2.92e6, 2.45
#: Paying out at 0.5, 2 and 10 m/s from rest at 300 N: a dashpot of ≈ 150 N·s/m takes 75, 300
#: and 1 500 N off each cable, so the cables unload partly, wholly, and far past slack.
PAY_OUT = (0.5, 2.0, 10.0)


def damping(lengths):
    return cable_damping(EA, lengths, MASS, 0.02)


def unloading_plant(model, speed):
    """The plant of `model` at rest at POSE with 300 N in every cable, its reels paying out at
    `speed` (m/s); an ideal cable commanded −speed · 300 N (its fast unloading). Returns
    (plant, context)."""
    lengths = GEOMETRY.cable_lengths(POSE)
    if model == "lumped_mass":
        plant = LumpedMassPlant(GEOMETRY, MASS, np.full(3, MASS / 6),
                                LumpedMassCable.like(lengths, 4, W, EA, MASS))
    else:
        cable = {"rigid": lambda: IdealCable(),
                 "elastic": lambda: ElasticWinchCable(lengths, EA, damping(lengths)),
                 "catenary": lambda: CatenaryWinchCable(lengths, W, EA, damping(lengths))}[model]()
        plant = CablePlant(GEOMETRY, MASS, np.full(3, MASS / 6), cable)
    context = plant.CreateDefaultContext()
    if model == "rigid":
        plant.SetState(context, POSE)
        plant.get_command_input_port().FixValue(context, np.full(12, -speed * 300.0 * 0.1))
        return plant, context
    if model == "lumped_mass":
        plant.SetStaticEquilibrium(context, POSE, tensions=np.full(12, 300.0))
    else:
        plant.SetStaticEquilibrium(context, POSE, np.full(12, 300.0))
    plant.get_command_input_port().FixValue(context, np.zeros(12))
    x = context.get_continuous_state_vector().CopyToVector()
    x[24:36] = -speed / plant.reel_radius               # θ̇ < 0 pays cable out
    context.SetContinuousState(x)
    return plant, context


def pulls_on_attachments(plant, context, model):
    """The cables' forces on the attachment points (m, 3) and the direction each pulls towards
    (m, 3): the chord L̂_k for straight cables, the catenary's own tangent at the attachment
    (from a cold solve, H e_h + V e_z) for a sagging one, the first segment for a chain (its
    force less the end half-segment's weight)."""
    x = context.get_continuous_state_vector().CopyToVector()
    attachments = GEOMETRY.attachment_points(x[:3])
    anchors = GEOMETRY.anchor_points()
    unit, lengths = unit_vectors(anchors, attachments)
    rates = -(unit * x[6:9]).sum(axis=1)
    cable = plant.cable
    if model == "lumped_mass":
        nodes = plant.nodes(x)
        _, force, _, _ = chain_accelerations(
            nodes, np.zeros_like(nodes), attachments, np.zeros_like(attachments), anchors,
            cable.unstretched_lengths - cable.reel_radius * x[12:24],
            -cable.reel_radius * x[24:36], cable.num_segments, W, EA, cable.damping)
        half = W * (cable.unstretched_lengths - cable.reel_radius * x[12:24]) / (
            2 * cable.num_segments)
        return force + half[:, None] * np.array([0.0, 0.0, 1.0]), nodes[:, 0] - attachments
    if model == "catenary":
        force, _ = cable.forces(attachments, anchors, unit, lengths, rates, x[12:], None)
        free = cable.unstretched_lengths - cable.reel_radius * x[12:24]
        s = ElasticCatenary(W, EA).solve(attachments, anchors, free)
        d = anchors - attachments
        e_h = d * [1.0, 1.0, 0.0] / np.hypot(d[:, 0], d[:, 1])[:, None]
        return force, (s.horizontal_tension[:, None] * e_h
                       + s.vertical_force[:, None] * np.array([0.0, 0.0, 1.0]))
    command = plant.get_command_input_port().Eval(context)
    tensions = cable.tensions(lengths, rates, x[12:], command)
    return unit * tensions[:, None], unit


@pytest.mark.parametrize("model", ["rigid", "elastic", "catenary", "lumped_mass"])
@pytest.mark.parametrize("speed", PAY_OUT)
def test_no_cable_model_pushes_while_unloading_fast(model, speed):
    """A cable paying out fast (stretch rate −0.5 to −10 m/s) pulls less, down to nothing,
    never negative, at the winch (`applied_tensions`, what the reel sees; no −0.0 either) and
    at the attachment (its force along the direction it pulls towards ≥ 0, and parallel to it
    to 1e-12). Past slack every straight or sagging cable pulls nothing: the end-effector falls
    freely (a = g, α = 0, to 1e-9 m/s²)."""
    plant, context = unloading_plant(model, speed)
    applied = plant.GetOutputPort("applied_tensions").Eval(context)
    assert np.all(applied >= 0.0) and not np.any(np.signbit(applied)), applied
    force, towards = pulls_on_attachments(plant, context, model)
    towards = towards / np.linalg.norm(towards, axis=1)[:, None]
    along = (force * towards).sum(axis=1)
    assert np.all(along >= 0.0), along
    np.testing.assert_allclose(force, along[:, None] * towards, rtol=0, atol=1e-12 * 300.0)
    if speed == PAY_OUT[-1] and model != "lumped_mass":
        assert np.all(applied == 0.0) and np.all(along == 0.0)
        xdot = plant.EvalTimeDerivatives(context).CopyToVector()
        np.testing.assert_allclose(xdot[6:12], [0, 0, -9.81, 0, 0, 0], rtol=0, atol=1e-9)
