"""The rope catalogue (`c4drake.model.ropes`) and its use in scenario files."""

import numpy as np
import pytest

from c4drake.errors import InputError
from c4drake.model import ropes
from c4drake.scenario import CableConfig


def test_steel_ropes_match_the_en_12385_4_table_values():
    """EN 12385-4's table for 6×19 IWRC grade 1770 lists 8 mm at 25.6 kg/100 m, 40.3 kN and
    12 mm at 57.6 kg/100 m, 90.7 kN (its factors W = 0.400, K = 0.356 applied to d²)."""
    eight, twelve = ropes.ROPES["steel_6x19_iwrc_8mm"], ropes.ROPES["steel_6x19_iwrc_12mm"]
    assert eight.mass_per_length == pytest.approx(0.256, rel=1e-3)
    assert eight.breaking_load == pytest.approx(40.3e3, rel=2e-3)
    assert twelve.mass_per_length == pytest.approx(0.576, rel=1e-3)
    assert twelve.breaking_load == pytest.approx(90.7e3, rel=2e-3)


def test_hmpe_ropes_are_an_order_lighter_than_steel_for_a_like_strength():
    steel, fibre = ropes.ROPES["steel_6x19_iwrc_8mm"], ropes.ROPES["hmpe_12strand_8mm"]
    assert fibre.breaking_load > steel.breaking_load
    assert fibre.weight_per_length < 0.15 * steel.weight_per_length
    # the fibre's density times its filled section
    assert fibre.mass_per_length == pytest.approx(975 * 0.55 * np.pi * 0.008**2 / 4, rel=1e-12)


def test_a_scenario_names_its_rope_or_gives_its_numbers():
    named = CableConfig(rope="hmpe_12strand_10mm")
    named.validate()
    rope = ropes.ROPES["hmpe_12strand_10mm"]
    assert named.weight() == rope.weight_per_length
    assert named.axial_stiffness() == rope.axial_stiffness
    assert named.catenary().weight_per_length == rope.weight_per_length
    given = CableConfig(weight_per_length=1.5)
    assert given.weight() == 1.5
    # the default cable: the 8 mm steel rope's weight, EA from its own numbers (unchanged)
    assert CableConfig().weight() == pytest.approx(2.511, rel=1e-3)
    assert CableConfig().axial_stiffness() == pytest.approx(2.915e6, rel=1e-3)


@pytest.mark.parametrize("fields, field", [(dict(rope="kevlar"), "plant.cable.rope"),
                                           (dict(weight_per_length=-1.0),
                                            "plant.cable.weight_per_length")])
def test_bad_rope_is_one_clear_error(fields, field):
    with pytest.raises(InputError, match=field):
        CableConfig(**fields).validate()
