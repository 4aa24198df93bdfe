"""A scenario resolved once (`c4drake.scenario.resolve`), the controller registry
(`c4drake.control.registry`, `c4drake.build.controllers`) and the build as steps that never call
controller design (issue 27, points 1 and 2)."""

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from c4drake.build import CONTROLLER_STEPS, build_closed_loop
from c4drake.model.cables import CABLE_MODELS
from c4drake.control.registry import CONTROLLERS
from c4drake.errors import InputError
from c4drake.scenario import load_scenario
from c4drake.scenario.resolve import resolve

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
BUILD = Path(__file__).resolve().parent.parent / "c4drake" / "build"


def test_the_controller_side_reads_the_controller_model_alone():
    s = load_scenario(DIAGRAMS / "composite_circle_elastic.yaml",
                      "{controller: {model: {mass: 90.0, inertia: [20.0, 20.0, 20.0], "
                      "axial_stiffness: 2.0e6}}}")
    heavier = dataclasses.replace(s, plant=dataclasses.replace(
        s.plant, mass=130.0, cable=dataclasses.replace(s.plant.cable, EA=3.0e6)))
    a, b = resolve(s), resolve(heavier)
    assert (a.plant.mass, b.plant.mass) == (s.plant.mass, 130.0)
    assert b.plant.axial_stiffness == 3.0e6
    for r in (a, b):
        assert r.controller_model.mass == 90.0
        assert r.controller_model.axial_stiffness == 2.0e6
    np.testing.assert_array_equal(a.controller_model.inertia, b.controller_model.inertia)


def test_every_registered_controller_has_a_build_step():
    assert set(CONTROLLER_STEPS) == set(CONTROLLERS)


def test_cable_capabilities_replace_the_name_sets():
    assert [n for n, m in CABLE_MODELS.items() if m.on_winches] == ["elastic", "catenary"]
    assert [n for n, m in CABLE_MODELS.items() if m.sags] == ["catenary", "lumped_mass"]
    assert [n for n, m in CABLE_MODELS.items() if m.takes_faults] == ["rigid"]
    assert CABLE_MODELS["catenary"].straight_twin == "elastic"


@pytest.mark.parametrize("override, message", [
    ("{plant: {model: rigid}, controller: {kind: cascade, period: 0.01}}",
     "controller.kind = 'cascade': needs cables on reels, plant.model one of "
     "['elastic', 'catenary'] (got 'rigid')"),
    ("{plant: {model: elastic}, controller: {kind: cascade, period: 0.0}}",
     "controller.period = 0.0: the cascade is sampled; must be > 0 (s)"),
    ("{plant: {model: lumped_mass}, estimator: {source: estimate}}",
     "estimator.source = 'estimate': needs plant.model one of ['rigid', 'elastic', "
     "'catenary'] (got 'lumped_mass'"),
])
def test_the_registry_entries_refuse_what_a_controller_cannot_run_in_one_line(override,
                                                                              message):
    with pytest.raises(InputError) as error:
        load_scenario(DIAGRAMS / "paper_circle_ramp_in.yaml", override)
    assert message in str(error.value) and "\n" not in str(error.value)


def test_the_build_refuses_the_lqr_without_its_designed_schedule():
    s = load_scenario(DIAGRAMS / "lqr_circle_elastic.yaml")
    with pytest.raises(InputError) as error:
        build_closed_loop(s)
    assert "controller.kind = 'lqr_scheduled'" in str(error.value)
    assert "\n" not in str(error.value)


def test_the_build_imports_no_design_and_no_study():
    for path in BUILD.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert not node.module.startswith(("c4drake.design", "c4drake.studies")), path
