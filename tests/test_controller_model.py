"""The controller side sees `controller.model` alone (issue 26, item 6): under model error
(`c4drake.studies.monte_carlo.perturbed`) every number held by the controller, the allocator and
the estimator, every gain of the LQR's schedule, and what they compute from given inputs equal
those of the nominal loop; so does the sag study's certified K."""

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.framework import LeafSystem

from c4drake.build import build_closed_loop, set_start_state
from c4drake.model.trajectories import CircleTrajectory
from c4drake.design import design_controller
from c4drake.scenario import load_scenario
from c4drake.studies.monte_carlo import perturbed

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
#: The systems on the controller's side of a loop (the plant, its faults and sensors are not).
CONTROLLER_SIDE = ("controller", "allocator", "state_estimator")
NOMINAL = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1e-6])
#: The issue's draw: mass +8 %, EA −15 %, reel inertia +15 %, CG (2, −1, 3) cm.
DRAWN = np.array([1.08, 0.85, 1.15, 0.02, -0.01, 0.03, 1e-6])
#: A slow circle (run for 0.3 s): few set-points, a cheap path check.
SHORT = CircleTrajectory(center=[0.0, 0.0, 3.0], radius=15.0, period=600.0, ramp_time=0.2)
#: The LQR's schedule on 2 × 2 nodes near the path's start, all held by the allocation.
SMALL_SCHEDULE = "schedule: {grid: 2, extent: 4.0}"
#: (name, scenario file, overrides): every shipped controller kind, true and estimated state,
#: straight and sagging cables, the straight and the sagging allocator.
CASES = (
    ("computed_torque", "paper_circle.yaml",
     "{plant: {model: elastic}, controller: {omega_n: 5.0, period: 0.001}, "
     "allocator: {t_min: 100, saturation: scale}}"),
    ("computed_torque_sag_estimate", "realistic_circle_z3.yaml",
     "{controller: {kind: computed_torque, omega_n: 5.0, period: 0.05}, "
     "allocator: {cables: catenary}, sensors: {encoders: {period: 0.05}}}"),
    ("lqr_scheduled", "lqr_circle_elastic.yaml", "{controller: {" + SMALL_SCHEDULE + "}}"),
    ("lqr_scheduled_estimate", "lqr_circle_elastic.yaml",
     "{plant: {model: catenary}, allocator: {t_min: 500}, estimator: {source: estimate}, "
     "controller: {" + SMALL_SCHEDULE + "}}"),
    ("composite", "composite_circle_elastic.yaml", "{}"),
    ("cascade_estimate", "realistic_circle_z3.yaml", "{}"),
    ("cascade", "realistic_circle_z3.yaml",
     "{plant: {model: elastic}, estimator: {source: true_state}, allocator: {t_min: 100}}"),
)


def _scenario(path, overrides):
    return dataclasses.replace(load_scenario(DIAGRAMS / path, overrides, duration=0.3),
                               trajectory=SHORT)


def numbers(obj, path="", out=None, seen=None):
    """{path: value} of every number an object holds, through its attributes, lists, tuples and
    dicts (each object once)."""
    out = {} if out is None else out
    seen = set() if seen is None else seen
    if isinstance(obj, (bool, int, float, np.number)):
        out[path] = np.array(float(obj))
    elif isinstance(obj, np.ndarray):
        if obj.dtype.kind in "biuf":
            out[path] = obj.astype(float)
        elif obj.dtype == object:
            for i, v in enumerate(obj.flat):
                numbers(v, f"{path}[{i}]", out, seen)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            numbers(v, f"{path}[{i}]", out, seen)
    elif isinstance(obj, dict):
        for k, v in obj.items():
            numbers(v, f"{path}[{k!r}]", out, seen)
    elif hasattr(obj, "__dict__") and not isinstance(obj, type) and id(obj) not in seen:
        seen.add(id(obj))
        for k, v in vars(obj).items():
            numbers(v, f"{path}.{k}", out, seen)
    return out


def _copy_state(source, context) -> None:
    """`source`'s state (not its parameters) into `context`."""
    if source.num_continuous_states():
        context.SetContinuousState(source.get_continuous_state_vector().CopyToVector())
    for i in range(source.num_discrete_state_groups()):
        context.SetDiscreteState(i, source.get_discrete_state(i).CopyToVector())
    for i in range(source.num_abstract_states()):
        context.SetAbstractState(i, copy.deepcopy(source.get_abstract_state(i).get_value()))


def _snapshot(system, root):
    """A context of `system` alone with its state in the diagram's context `root`."""
    own = system.CreateDefaultContext()
    own.SetTime(root.get_time())
    _copy_state(system.GetMyContextFromRoot(root), own)
    return own


def _computed(system, source, inputs):
    """What `system` computes from `inputs` ({port name: value}) and the state of the context
    `source` (of a like system): its numeric parameters, outputs, its state's derivatives and
    its discrete update."""
    own = system.CreateDefaultContext()
    own.SetTime(source.get_time())
    _copy_state(source, own)
    out = {f"parameter {i}": own.get_numeric_parameter(i).CopyToVector()
           for i in range(own.num_numeric_parameter_groups())}
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(own, value)
    for k in range(system.num_output_ports()):
        port = system.get_output_port(k)
        value = port.Eval(own)
        out[f"output {port.get_name()}"] = np.asarray(value, dtype=float)
    if own.num_continuous_states():
        out["derivatives"] = system.EvalTimeDerivatives(own).CopyToVector()
    if own.num_discrete_state_groups():
        update = system.AllocateDiscreteVariables()
        system.CalcForcedDiscreteVariableUpdate(own, update)
        out["discrete update"] = np.concatenate(
            [update.get_vector(i).CopyToVector() for i in range(update.num_groups())])
    return out


def fingerprint(scenario, inputs=None):
    """Every number on the controller's side of the loop of `scenario` (`numbers` of its
    systems) and what each computes (`_computed`) from `inputs` ({system: {port: value}};
    default: those of this loop at its start state, also with 30 × the desired wrench, which
    saturates the allocation). Returns (fingerprint, inputs, the plant's `numbers`)."""
    loop = build_closed_loop(scenario, schedule=design_controller(scenario))
    diagram = loop.diagram
    plant = numbers(loop.plant, "plant")
    result = {}                 # before anything is computed: caches are not the model
    for name in CONTROLLER_SIDE:
        if diagram.HasSubsystemNamed(name):
            system = diagram.GetSubsystemByName(name)
            assert isinstance(system, LeafSystem)
            result.update({f"{name} {k}": v for k, v in numbers(system, name).items()})
    context = diagram.CreateDefaultContext()
    set_start_state(loop, scenario, context)
    context.SetTime(0.1)
    if inputs is None:
        inputs = {}
        for name in CONTROLLER_SIDE:
            if not diagram.HasSubsystemNamed(name):
                continue
            system = diagram.GetSubsystemByName(name)
            own = system.GetMyContextFromRoot(context)
            inputs[name] = {system.get_input_port(k).get_name():
                            np.array(system.get_input_port(k).Eval(own), dtype=float)
                            for k in range(system.num_input_ports())
                            if system.get_input_port(k).HasValue(own)}
        inputs["state"] = {name: _snapshot(diagram.GetSubsystemByName(name), context)
                           for name in inputs}
    for name, fixed in inputs.items():
        if name == "state":
            continue
        system = diagram.GetSubsystemByName(name)
        own = inputs["state"][name]
        result.update({f"{name} {k}": v for k, v in _computed(system, own, fixed).items()})
        if "desired_wrench" in fixed:
            saturating = {**fixed, "desired_wrench": 30.0 * fixed["desired_wrench"]}
            result.update({f"{name} {k} (saturating)": v
                           for k, v in _computed(system, own, saturating).items()})
    return result, inputs, plant


def _differences(a, b, rtol=1e-12):
    """The entries of fingerprint `b` that differ from `a`: (key, largest change, largest
    change relative to the entry's largest value)."""
    assert a.keys() == b.keys()
    out = []
    for key in a:
        x, y = np.broadcast_arrays(a[key], b[key])
        if not np.allclose(x, y, rtol=rtol, atol=1e-9, equal_nan=True):
            change = float(np.nanmax(np.abs(y - x)))
            scale = max(np.nanmax(np.abs(x)), np.nanmax(np.abs(y)))
            out.append((key, f"{change:.4g}", f"{change / scale:.3g}"))
    return out


@pytest.mark.parametrize("name,path,overrides", CASES, ids=[c[0] for c in CASES])
def test_a_drawn_plant_leaves_the_controller_side_unchanged(name, path, overrides):
    """Drawn (mass, EA, reel inertia, CG) against nominal, and the plant's rope weight and
    damping ratio changed alone: every number of the controller, allocator and estimator, and
    what they compute from the nominal loop's inputs, unchanged to 1e-12 relative."""
    scenario = _scenario(path, overrides)
    nominal = perturbed(scenario, NOMINAL, seed=1)
    reference, inputs, plant = fingerprint(nominal)
    assert any(k.startswith("controller output") for k in reference)
    cable = nominal.plant.cable
    variants = {"drawn": perturbed(scenario, DRAWN, seed=1),
                "rope weight ×1.3": dataclasses.replace(nominal, plant=dataclasses.replace(
                    nominal.plant, cable=dataclasses.replace(
                        cable, weight_per_length=1.3 * cable.weight()))),
                "damping ratio ×3": dataclasses.replace(nominal, plant=dataclasses.replace(
                    nominal.plant, cable=dataclasses.replace(
                        cable, damping_ratio=3.0 * cable.damping_ratio)))}
    for label, variant in variants.items():
        held, _, drawn_plant = fingerprint(variant, inputs)
        if label == "drawn":
            assert len(_differences(plant, drawn_plant)) >= 4       # mass, inertia, EA, J_r
        changed = _differences(reference, held)
        assert not changed, f"{label}: {len(changed)} numbers changed, {changed[:6]}"


def test_the_certified_gain_on_sagging_cables_is_the_nominal_one():
    """The sag study's K = r ∂T/∂x_ee (`computed_torque_on_sag`: computed torque and the sagging
    allocation) equal for the drawn plant and the nominal one to 1e-9 relative; its plant's
    Φ differs."""
    from c4drake.studies.cascade_loop import computed_torque_on_sag

    scenario = _scenario(*CASES[1][1:])
    scenario = dataclasses.replace(scenario, controller=dataclasses.replace(
        scenario.controller, period=0.001))      # the cascade built beside it needs 1 kHz
    p = scenario.start_position()
    Phi, _, K = computed_torque_on_sag(perturbed(scenario, NOMINAL), p)
    Phi_drawn, _, K_drawn = computed_torque_on_sag(perturbed(scenario, DRAWN), p)
    assert np.abs(Phi_drawn - Phi).max() > 1e-6
    assert np.abs(K_drawn - K).max() <= 1e-9 * np.abs(K).max()


@pytest.mark.parametrize("path", sorted(DIAGRAMS.glob("*.yaml")), ids=lambda p: p.stem)
def test_a_shipped_scenario_is_its_own_controller_view(path):
    """No shipped file sets `controller.model`: the controller's view is the scenario itself,
    so every loop is built as before."""
    scenario = load_scenario(path, check_motion=False)
    assert scenario.controller.model.is_exact()
    assert scenario.controller_view() is scenario


def test_the_controller_model_defaults_to_the_plants_and_its_view_is_exact():
    """`resolved` takes the plant's value for each field not given (the new rope weight and
    damping ratio too); the view's plant carries the model and its own model is exact."""
    from c4drake.scenario import ControllerModelConfig

    scenario = load_scenario(DIAGRAMS / "realistic_circle_z3.yaml", check_motion=False)
    plant, cable = scenario.plant, scenario.plant.cable
    model = ControllerModelConfig(mass=90.0, weight_per_length=2.0).resolved(plant, 1.0)
    assert (model.mass, model.weight_per_length) == (90.0, 2.0)
    assert model.axial_stiffness == cable.axial_stiffness()
    assert model.reel_inertia == cable.reel_inertia
    assert model.damping_ratio == cable.damping_ratio
    assert model.cg_offset == [0.0, 0.0, 0.0]
    assert model.inertia == pytest.approx([plant.mass / 6.0] * 3, rel=1e-15)
    view = dataclasses.replace(scenario, controller=dataclasses.replace(
        scenario.controller, model=ControllerModelConfig(
            axial_stiffness=2.0e6, damping_ratio=0.05))).controller_view()
    assert view.controller.model.is_exact()
    assert view.plant.cable.axial_stiffness() == 2.0e6
    assert view.plant.cable.damping_ratio == 0.05
    assert view.plant.cable.weight() == cable.weight() and view.plant.mass == plant.mass


@pytest.mark.parametrize("field,value", [("controller: {model: {weight_per_length: -1.0}}",
                                          "controller.model.weight_per_length"),
                                         ("controller: {model: {damping_ratio: .nan}}",
                                          "controller.model.damping_ratio"),
                                         ("plant: {cable: {EA: 0.0}}", "plant.cable.EA")])
def test_bad_model_fields_are_refused_naming_them(field, value):
    from c4drake.errors import InputError

    with pytest.raises(InputError, match=value.replace(".", r"\.") + " = .*: must be"):
        load_scenario(DIAGRAMS / "realistic_circle_z3.yaml", "{" + field + "}",
                      check_motion=False)


def test_a_print_is_planned_on_the_controllers_model(tmp_path):
    """`c4drake print --no-simulate` with sag: the plan (trajectory.csv, cable_lengths.csv)
    of a plant 8 % heavier with its CG moved and its EA and rope weight changed equals the
    nominal plan when the controller's model is the nominal one; that of the exact model
    differs."""
    from c4drake import cli

    toolpath = tmp_path / "small.gcode"
    toolpath.write_text("G21\nG90\nM83\nG0 X-400 Y-250 Z50\nG1 X500 E1350 F15000\n")
    scenario = DIAGRAMS / "house_print.yaml"
    base = load_scenario(scenario, check_motion=False)
    mass, cg, cable = base.plant.mass, base.plant.cg_offset, base.plant.cable
    drawn = (f"plant: {{mass: {1.08 * mass!r}, cg_offset: [0.02, -0.01, -0.17], "
             f"cable: {{EA: {0.85 * cable.axial_stiffness()!r}, "
             f"weight_per_length: {1.3 * cable.weight()!r}}}}}")
    nominal = (f"controller: {{model: {{mass: {mass!r}, cg_offset: {list(cg)!r}, "
               f"axial_stiffness: {cable.axial_stiffness()!r}, "
               f"weight_per_length: {cable.weight()!r}}}}}")
    plans = {}
    for label, overrides in (("nominal", ""), ("drawn, nominal model", drawn + ", " + nominal),
                             ("drawn, exact model", drawn)):
        out = tmp_path / label.replace(" ", "_").replace(",", "")
        assert cli.main(["print", str(scenario), str(toolpath), "--out", str(out),
                         "--set", "{printing: {sag: true}, " + overrides + "}",
                         "--no-simulate", "--no-progress"]) == 0
        plans[label] = [np.genfromtxt(out / name, delimiter=",", skip_header=1)
                        for name in ("trajectory.csv", "cable_lengths.csv")]
    for a, b in zip(plans["nominal"], plans["drawn, nominal model"]):
        assert a.shape == b.shape and np.allclose(a, b, rtol=1e-12, atol=1e-12)
    assert not all(a.shape == b.shape and np.allclose(a, b, rtol=1e-9, atol=1e-9)
                   for a, b in zip(plans["nominal"], plans["drawn, exact model"]))


def test_a_catalogue_rope_is_drawn_through_its_EA():
    """`perturbed` of a plant on a catalogue rope (`plant.cable.rope`, sagging_circle.yaml): the
    drawn EA is `plant.cable.EA`, 0.85 × the rope's, its weight the rope's; the controller's
    model keeps the rope's EA and weight."""
    from c4drake.model.ropes import rope

    scenario = load_scenario(DIAGRAMS / "sagging_circle.yaml", check_motion=False)
    catalogue = rope(scenario.plant.cable.rope)
    drawn = perturbed(scenario, DRAWN)
    assert drawn.plant.cable.axial_stiffness() == pytest.approx(
        0.85 * catalogue.axial_stiffness, rel=1e-15)
    assert drawn.plant.cable.weight() == catalogue.weight_per_length
    model = drawn.controller_view().plant.cable
    assert (model.axial_stiffness(), model.weight()) == (catalogue.axial_stiffness,
                                                         catalogue.weight_per_length)
