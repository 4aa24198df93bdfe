"""Controller design on the controller's model of the plant, a step before the build: the
scheduled LQR's gains (`lqr_schedule`) on the regulating loop's operating points
(`linearization`)."""

from __future__ import annotations

from c4drake.design.lqr_schedule import design_schedule


def design_controller(scenario):
    """What the scenario's controller needs designed before `c4drake.build.build_closed_loop`
    (its `schedule` argument): the scheduled LQR's `GainSchedule` (`design_schedule`, on the
    controller's model), None for the other controllers."""
    if scenario.controller.kind == "lqr_scheduled":
        return design_schedule(scenario)
    return None
