"""The cable-model interface: a model registered in one place reaches the scenario, the builder,
the plant and its linearisation."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from c4drake.cables import CABLE_MODELS, CableModel, IdealCable, register_cable_model
from c4drake.errors import InputError
from c4drake.scenario import load_scenario
from c4drake.simulation import simulate
from c4drake.studies import linearization as an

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
