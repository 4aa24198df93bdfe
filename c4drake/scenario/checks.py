"""The scenario's checks that relate its sections: which controller fits which plant and
feedback (the entries of `c4drake.control.registry`, the cable models' capabilities), faults on
a plant that takes them, the size of the log, the start and the path inside the workspace, and
the commands against the tension limits along the path (the feasibility LP). The sections'
own fields are checked by their `validate` (`c4drake.scenario.schema`)."""

from __future__ import annotations

import numpy as np

from c4drake.model.cables import CABLE_MODELS
from c4drake.control.registry import CONTROLLERS
from c4drake.errors import InputError
from c4drake.model.feasibility import FeasibilityLP
from c4drake.model.robots import GenericRobot
from c4drake.model.wrench import GRAVITY as GRAVITY_ACCELERATION
from c4drake.model.tensions import limits_text
from c4drake.validation import vector3

#: The most log samples a simulation keeps (≈ 5 GB: 62 numbers a sample, in memory).
MAX_LOG_SAMPLES = 10_000_000


#: The robot's values a generic robot gives the plant and the allocator (`apply_robot`).
ROBOT_FIELDS = (("plant.mass", "mass"), ("plant.cg_offset", "com"), ("plant.inertia", "inertia"),
                 ("allocator.t_min", "t_min"), ("allocator.t_max", "t_max"))


def _limit(limits: np.ndarray):
    """A robot's per-cable limits as the allocator's field: one number when all are equal."""
    return float(limits[0]) if np.ptp(limits) == 0.0 else limits.tolist()


def robot_values(robot) -> dict:
    """{field: value} of a `CableRobot` for the scenario's plant and allocator (its tension
    limits one number when equal for every cable, else one per cable)."""
    return {"plant.mass": robot.mass, "plant.cg_offset": robot.com.tolist(),
            "plant.inertia": robot.inertia.tolist(), "allocator.t_min": _limit(robot.t_min),
            "allocator.t_max": _limit(robot.t_max)}


def scenario_field(scenario, field):
    part, name = field.split(".")
    return getattr(getattr(scenario, part), name)


def check_robot_values(scenario) -> None:
    """InputError unless the plant's and the allocator's values are the generic robot's."""
    for field, value in robot_values(scenario.geometry.robot()).items():
        if not np.array_equal(np.asarray(scenario_field(scenario, field), dtype=float), value):
            raise InputError(f"{field} = {scenario_field(scenario, field)!r}: a generic robot gives it "
                             f"(geometry.{dict(ROBOT_FIELDS)[field]} = {value!r}); leave "
                             f"{field} out (c4drake.scenario.apply_robot fills it)")


def models_that(capability) -> list[str]:
    """The registered cable models (`plant.model`) with `capability(model class)`."""
    return [name for name, model in CABLE_MODELS.items() if capability(model)]


def estimable(model) -> bool:
    """Whether the estimator has the forward kinematics of these cables: straight cables
    without state of their own (the rigid plant) or cables on winches (stretch and sag)."""
    return not model.has_state or model.on_winches


def check_fault_plant(scenario) -> None:
    """InputError if the scenario has faults and its plant's cables take none."""
    if scenario.faults and not CABLE_MODELS[scenario.plant.model].takes_faults:
        raise InputError(f"plant.model = {scenario.plant.model!r}: fault injection needs "
                         f"plant.model one of {models_that(lambda m: m.takes_faults)}")


def check_controller(scenario) -> None:
    """InputError unless the controller (`controller.kind`, its `ControllerKind`) fits the
    plant's cables, the feedback (`estimator.source`), the sampling, the faults and the
    orientation profile."""
    kind = CONTROLLERS[scenario.controller.kind]
    model = scenario.plant.model
    cable = CABLE_MODELS[model]
    source, period = scenario.estimator.source, scenario.controller.period
    if source not in kind.feedback:
        raise InputError(f"estimator.source = {source!r}: controller.kind = {kind.name!r} "
                         f"takes one of {list(kind.feedback)}")
    if source == "estimate" and not estimable(cable):
        raise InputError(f"estimator.source = 'estimate': needs plant.model one of "
                         f"{models_that(estimable)} (got {model!r}: the estimator has no "
                         "forward kinematics of these cables)")
    if kind.needs_winches and not cable.on_winches:
        raise InputError(f"controller.kind = {kind.name!r}: needs cables on reels, plant.model "
                         f"one of {models_that(lambda m: m.on_winches)} (got {model!r})")
    if kind.sampled and not period > 0.0:
        raise InputError(f"controller.period = {period!r}: the {kind.name} is sampled; must be "
                         "> 0 (s)")
    if kind.no_faults and scenario.faults:
        raise InputError(f"faults: the {kind.name} takes no faults ({kind.no_faults})")
    if kind.reads_encoders and source == "estimate":
        encoders = scenario.sensors.encoders.period
        if encoders != period:
            raise InputError(f"sensors.encoders.period = {encoders!r}: the {kind.name} reads "
                             "its encoders at its own instants; must be controller.period, "
                             f"{period:g} s")
        reading = scenario.estimator.period
        if reading is not None and reading < encoders:
            raise InputError(f"estimator.period = {reading!r}: must be at least the encoders' "
                             f"period, {encoders:g} s")
    if kind.no_orientation and scenario.orientation is not None:
        raise InputError(f"controller.kind = {kind.name!r}: takes no orientation profile "
                         f"({kind.no_orientation})")


def check_log_size(scenario) -> None:
    """For a simulation: InputError if the loggers would hold more than `MAX_LOG_SAMPLES`
    samples (the run would not fit in memory)."""
    if scenario.log_period > 0.0:
        samples = scenario.simulation_duration() / scenario.log_period
        if samples > MAX_LOG_SAMPLES:
            raise InputError(
                f"log_period = {scenario.log_period!r}: a {scenario.simulation_duration():g} s run "
                f"would log {samples:.3g} samples, must be at most {MAX_LOG_SAMPLES:.0e} "
                f"(about 0.5 kB each, in memory and again in result.npz); raise log_period "
                "or shorten the run")


def check_motion(scenario) -> None:
    """For a simulation: raise InputError unless the start and the path (sampled over the
    run) lie inside the frame, |x|, |y| < a/2 − s/2 and max h_lower < z < H − s/2 (the
    end-effector centre; `diagrams/conventions.md`), naming the first offending point.

    Separate from `validate`: a workspace study may take an outline outside that range."""
    duration = scenario.simulation_duration()
    g = scenario.geometry
    if isinstance(g, GenericRobot):
        low, high = g.workspace_box()
        allowed = (f"must lie inside the robot's box (geometry.box), {low.tolist()} < "
                   f"(x, y, z) < {high.tolist()} m")

        def outside(p):
            p = np.atleast_2d(p)
            return np.any((p <= low) | (p >= high), axis=1)
    else:
        half = 0.5 * (g.frame_side - g.ee_side)
        z_lo, z_hi = max(g.lower_pulley_heights), g.frame_height - 0.5 * g.ee_side
        allowed = (f"must lie inside the frame, |x|, |y| < {half:g} m and "
                   f"{z_lo:g} m (highest lower pulley) < z < {z_hi:g} m")

        def outside(p):
            p = np.atleast_2d(p)
            return ((np.abs(p[:, 0]) >= half) | (np.abs(p[:, 1]) >= half)
                    | (p[:, 2] <= z_lo) | (p[:, 2] >= z_hi))

    if scenario.initial_position is not None and outside(vector3(
            scenario.initial_position, "initial_position"))[0]:
        raise InputError(f"initial_position = {scenario.initial_position!r}: {allowed}")
    t, p, _, _ = scenario.path_samples(duration)
    bad = np.flatnonzero(outside(p))
    if bad.size:
        i = bad[0]
        field = {"CircleTrajectory": "trajectory.center/radius",
                 "ContourWallTrajectory": "trajectory (outline, base_height, layers)",
                 "WaypointTrajectory": "trajectory.positions",
                 "PrintTrajectory": "trajectory (the planned print)"}[
                     type(scenario.trajectory).__name__]
        raise InputError(f"{field}: the path at t = {t[i]:.3g} s, point "
                         f"{np.round(p[i], 3).tolist()}, {allowed}")


def tension_limit_warnings(scenario) -> list[str]:
    """Where the trajectory asks for more than the tension limits allow, as messages.

    The command checked is the computed-torque law (eq. 24) with the controller's model on
    the sampled path at rest orientation: w = [m (q̈_d + k_p e + k_v ė) − m g ;
    (R c) × m (q̈_d + …) − (R c) × m g] — e = 0 along the path, e_0 = q_d(0) − p_0 at
    t = 0 when the start is off the path — and its feasibility within [t_min, t_max] is the
    workspace LP's verdict (`FeasibilityLP`, eq. 3): a tension margin s* < 0 means the
    tension limits would have to widen by |s*| N. The rotational dynamics' ω × I ω and the
    pose's orientation are left out (the robot stays level along the planned path). The
    cascade's set-points are solved with sag where they are made (an infeasible one shows
    in its `allocation_status`), so the straight-cable check does not apply to it.
    """
    if not CONTROLLERS[scenario.controller.kind].commands_wrench:
        return []
    mass, _, cg = scenario.controller.model.resolve(scenario.plant, scenario.geometry.ee_side)
    gains = scenario.controller.gains()
    t, p, _, a = scenario.path_samples(max_samples=601)
    a = a.copy()
    p0 = scenario.start_position()
    e0 = p[0] - p0
    positions = p.copy()
    positions[0] = p0
    a[0] += np.asarray(gains.kp) * e0 + np.asarray(gains.kv) * (
        scenario.trajectory.evaluate(0.0)[1])
    force = mass * (a - np.array([0.0, 0.0, -GRAVITY_ACCELERATION]))
    wrench = np.hstack([force, np.cross(cg, force)])
    t_min, t_max = scenario.allocator.bounds(scenario.geometry.num_cables)
    lp = FeasibilityLP(scenario.geometry.num_cables, t_min, t_max)
    Js = scenario.geometry.jacobians(positions)
    margins = np.array([lp.solve(J, w).margin for J, w in zip(Js, wrench)])
    messages = []
    off_path = np.linalg.norm(e0) > 0.0
    if margins[0] < 0.0 and off_path:
        messages.append(
            f"initial_position: the start is {np.linalg.norm(e0):.3g} m off the path, so the "
            f"command at t = 0 s (force {np.linalg.norm(force[0]) / 1e3:.4g} kN) exceeds the "
            f"tension limits {limits_text(t_min, t_max)} by "
            f"{-margins[0]:.4g} N; the allocator will saturate")
    bad = np.flatnonzero(margins[1:] < 0.0) + 1 if off_path else np.flatnonzero(margins < 0.0)
    if bad.size:
        messages.append(
            f"trajectory: from t = {t[bad[0]]:.3g} s ({bad.size} of {len(t)} samples up "
            f"to t = {t[bad[-1]]:.3g} s) the path's feedforward exceeds the tension limits "
            f"{limits_text(t_min, t_max)} by up to "
            f"{-margins[bad].min():.4g} N; the allocator will saturate")
    return messages
