"""The controllers a scenario can name (`controller.kind`) and what each needs of the plant and
of the loop, as `c4drake.model.cables.register_cable_model` is for the plant's cables and
`c4drake.model.tensions.register` for the allocator's methods. The scenario's checks read these
entries (`c4drake.scenario.checks.check_controller`) instead of rules per controller; the step
that adds each to a diagram is registered under the same name in `c4drake.build.controllers`.

Adding a controller: its law (`c4drake/<law>.py`) and system (`c4drake/systems/`), one
`register_controller` line here, its build step (`@controller_step` in
`c4drake.build.controllers`) and its tests.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class ControllerKind:
    """What a controller needs. `needs_winches`: the plant's cables wound on winches
    (`CableModel.on_winches`); `sampled`: `controller.period` > 0; `no_faults`,
    `no_orientation`: why it takes no faults or no orientation profile ("" if it takes them);
    `feedback`: the `estimator.source`s it runs on; `reads_encoders`: with the estimate it reads
    the encoders itself at its own instants; `commands_wrench`: its command is a wrench whose
    feasibility along the path the start-up check tests (`Scenario.tension_limit_warnings`);
    `drives_winches`: it drives the plant's winches itself (no allocator); `reel_torques`: its
    reel torques join the allocator's before the plant."""

    name: str
    needs_winches: bool = False
    sampled: bool = False
    no_faults: str = ""
    no_orientation: str = ""
    feedback: tuple = ("true_state", "estimate")
    reads_encoders: bool = False
    commands_wrench: bool = True
    drives_winches: bool = False
    reel_torques: bool = False


#: The registered controllers, by `controller.kind`, in registration order.
CONTROLLERS: dict[str, ControllerKind] = {}


def register_controller(name: str, **needs) -> ControllerKind:
    """Register the controller `name` with its `ControllerKind` fields `needs`."""
    CONTROLLERS[name] = ControllerKind(name, **needs)
    return CONTROLLERS[name]


#: The paper's computed torque (eq. 24), `c4drake.control.control_law`.
register_controller("computed_torque")
#: LQR with computed torque's inverse-optimal weights, gains scheduled over the workspace
#: (`c4drake.control.lqr`, designed by `c4drake.design.lqr_schedule`).
register_controller("lqr_scheduled")
#: Winch loops on the set-points of the inverse kinematics with sag under an outer loop
#: (`c4drake.control.cascade`).
register_controller("cascade", needs_winches=True, sampled=True,
                    no_faults="its set-points are planned for every cable",
                    reads_encoders=True, commands_wrench=False, drives_winches=True)
#: Computed torque plus stretch damping on the reels (`c4drake.control.composite`).
register_controller("composite", needs_winches=True, reel_torques=True,
                    no_orientation="the platform is held level, θ_d = 0")
