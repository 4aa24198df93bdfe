"""The controllers' build steps, one per registered controller (`c4drake.control.registry`),
each making the controller of a resolved scenario (`c4drake.scenario.resolve.Resolved`) from
the controller's model alone (`Resolved.controller_model`); `add_controller` adds the one of
`controller.kind` as "controller"."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np

from c4drake.model.allocation import Allocator
from c4drake.model.cables import cable_damping
from c4drake.control.cascade import elastic_setpoints, joint_reference, sagging_setpoints
from c4drake.model.catenary import ElasticCatenary
from c4drake.control.registry import CONTROLLERS
from c4drake.errors import InputError
from c4drake.scenario.resolve import Resolved, resolve
from c4drake.systems.cascade_controller import CascadeController
from c4drake.systems.composite_controller import CompositeController
from c4drake.systems.computed_torque import ComputedTorqueController
from c4drake.systems.scheduled_lqr import ScheduledLqrController

#: The build step of each registered controller: step(resolved, plant) → the controller system.
CONTROLLER_STEPS: dict = {}

#: The weight (N/m) of the estimator's rope for straight elastic cables (`plant.model:
#: elastic`): the elastic catenary's w → 0 limit is the straight cable of eq. 4 (Irvine 1981);
#: at this weight a 50 m span under 100 N sags by w ℓ² / 8H ≈ 3e-12 m.
STRAIGHT_ROPE_WEIGHT = 1.0e-9


def controller_step(name: str):
    """Decorator: the build step of the registered controller `name`."""
    if name not in CONTROLLERS:
        raise ValueError(f"controller {name!r} is not registered (c4drake.control.registry)")

    def register(step):
        CONTROLLER_STEPS[name] = step
        return step
    return register


def resolved(loop) -> Resolved:
    """`loop` if it is a `Resolved` record, else the record of the scenario `loop`."""
    return loop if isinstance(loop, Resolved) else resolve(loop)


def controller_rope(loop) -> ElasticCatenary:
    """The controller's model of the cables as an `ElasticCatenary`: the rope weight and EA of
    the controller's model; for straight cables the weightless limit (`STRAIGHT_ROPE_WEIGHT`)."""
    model = resolved(loop).controller_model
    weight = model.weight_per_length if model.cable_model.sags else STRAIGHT_ROPE_WEIGHT
    return ElasticCatenary(weight, model.axial_stiffness)


@controller_step("computed_torque")
def computed_torque(r: Resolved, plant=None) -> ComputedTorqueController:
    """Computed torque (eq. 24) with the resolved gains; the orientation ports when the scenario
    has an orientation profile."""
    model = r.controller_model
    return ComputedTorqueController(model.mass, model.inertia, model.cg_offset, r.gains,
                                    r.scenario.orientation is not None)


@controller_step("lqr_scheduled")
def scheduled_lqr(r: Resolved, plant=None) -> ScheduledLqrController:
    """The scheduled LQR with the designed `Resolved.schedule`, on the controller's model's
    cables built at the reference position (for sagging cables their straight twin, on which
    the LQR is designed: `CableModel.straight_twin`)."""
    if r.schedule is None:
        raise InputError("controller.kind = 'lqr_scheduled': the build needs its gain "
                         "schedule, designed before it (c4drake.design.design_controller)")
    model, allocation = r.controller_model, r.scenario.allocator
    return ScheduledLqrController(
        r.geometry, r.schedule, model.cable(r.reference_position, model.cable_model.straight_twin),
        allocation.make_method(r.num_cables), allocation.saturation, model.mass, model.inertia,
        model.cg_offset)


@controller_step("composite")
def composite(r: Resolved, plant=None) -> CompositeController:
    """Computed torque with the resolved gains plus the fast term of `controller.composite`,
    on the controller's model of the end-effector, ropes and reels."""
    model, config = r.controller_model, r.scenario.controller.composite
    return CompositeController(
        r.geometry, model.mass, model.inertia, model.cg_offset, r.gains, model.reel_radius,
        model.reel_inertia, model.axial_stiffness, config.fast_damping, config.reel_feedforward)


def make_composite_controller(loop, gains=None) -> CompositeController:
    """The `composite` controller of a scenario or resolved record, with `gains` in place of
    the record's where given."""
    r = resolved(loop)
    return composite(r if gains is None else dataclasses.replace(r, gains=gains))


def make_joint_reference(loop, hold=None, progress=None):
    """The cascade's set-points (`c4drake.control.cascade.joint_reference`) along the scenario's path,
    sampled every `controller.cascade.setpoint_spacing` s over the run, or held at the point
    `hold` (a regulator): with sag for sagging cables, else straight elastic cables with the
    scenario's tension method; the controller's model of the end-effector, ropes and dashpots.
    Planned again only when what it is planned from changed (`_planning_inputs`; always with
    `progress`)."""
    r = resolved(loop)
    key = None if progress is not None else _planning_inputs(r, hold)
    if key is None:
        return _plan_joint_reference(r, hold, progress)
    if _PLANNED.get("key") != key:
        _PLANNED.update(key=key, reference=_plan_joint_reference(r, hold))
    return _PLANNED["reference"]


#: The last set-points planned (`make_joint_reference`) and the bytes of what they were planned
#: from: the runs of a Monte-Carlo plan the same path on the same controller's model, once.
_PLANNED: dict = {}


def _planning_inputs(r: Resolved, hold) -> bytes:
    """Everything `_plan_joint_reference` reads, pickled: equal bytes, equal set-points (None
    for a path that does not pickle: planned every time)."""
    scenario, model = r.scenario, r.controller_model
    try:
        return pickle.dumps((
            r.geometry, scenario.allocator, scenario.trajectory,
            scenario.controller.cascade.setpoint_spacing, r.duration, r.start_position,
            None if hold is None else np.asarray(hold, dtype=float), model.cable_model.name,
            model.mass, model.cg_offset, model.axial_stiffness, model.damping_ratio,
            model.weight_per_length))
    except (pickle.PicklingError, TypeError, AttributeError):
        return None


def _plan_joint_reference(r: Resolved, hold, progress=None):
    scenario, model = r.scenario, r.controller_model
    geometry, allocation = r.geometry, scenario.allocator
    if model.cable_model.sags:
        solve = sagging_setpoints(geometry, controller_rope(r), *allocation.uniform_bounds(
            geometry.num_cables, "the cascade"), allocation.t_ref)
    else:
        solve = elastic_setpoints(geometry, Allocator(
            allocation.make_method(geometry.num_cables), allocation.saturation, model.mass,
            model.cg_offset), model.axial_stiffness)
    if hold is not None:
        return joint_reference(np.zeros(1), np.asarray(hold, dtype=float).reshape(1, 3),
                               np.zeros((1, 3)), model.mass, solve, model.cg_offset, progress)
    spacing = scenario.controller.cascade.setpoint_spacing
    t = np.linspace(0.0, r.duration, max(2, int(np.ceil(r.duration / spacing)) + 1))
    p, v, a = scenario.trajectory.evaluate(t)
    # The dashpots of the plant's cables (`ElasticWinchCable.from_scenario`): on the straight
    # lengths at the start, the reels' zero.
    damping = cable_damping(model.axial_stiffness, geometry.cable_lengths(r.start_position),
                            model.mass, model.damping_ratio)
    return joint_reference(t, p, a, model.mass, solve, model.cg_offset, progress, geometry,
                           damping, v)


def make_cascade(loop, cable, hold=None) -> CascadeController:
    """The `CascadeController` for the plant's winch `cable` model (its reels' zero),
    regulating to `hold` if given, else following the path (`make_joint_reference`)."""
    r = resolved(loop)
    scenario, model = r.scenario, r.controller_model
    allocation = scenario.allocator
    return CascadeController(
        r.geometry, make_joint_reference(r, hold), scenario.controller.cascade.gains(),
        cable.unstretched_lengths, cable.reel_radius, model.reel_inertia, r.period,
        model.mass, model.cg_offset, scenario.estimator.source == "estimate",
        allocation.uniform_bounds(r.num_cables, "the cascade"),
        controller_rope(r) if model.cable_model.sags else None, allocation.t_ref)


@controller_step("cascade")
def cascade(r: Resolved, plant) -> CascadeController:
    """The cascade on the plant's winches, following the path or holding `Resolved.hold`
    (`make_cascade`)."""
    return make_cascade(r, plant.cable, r.hold)


def make_controller(loop, gains=None, reference_position=None, schedule=None):
    """The controller of `controller.kind` (its `CONTROLLER_STEPS` entry) for a scenario or a
    resolved record, with `gains`, `reference_position`, `schedule` in place of the record's
    where given; the cascade needs the plant and is made by `make_cascade`."""
    r = resolved(loop)
    changes = {name: value for name, value in (
        ("gains", gains), ("reference_position", reference_position), ("schedule", schedule))
        if value is not None}
    if changes:
        r = dataclasses.replace(r, **changes)
    return CONTROLLER_STEPS[r.scenario.controller.kind](r)
