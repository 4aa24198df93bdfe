"""The closed loop as a Drake Diagram, built from a resolved scenario: the steps
(`closed_loop`) and the controllers' steps (`controllers`)."""

from c4drake.build.closed_loop import (ClosedLoop, add_allocator, add_composite_torques,
                                       add_control_loop, add_controller, add_drums,
                                       add_estimator, add_external_sensors, add_faults,
                                       add_logging, add_plant, add_sensors,
                                       add_state_estimator, add_trajectory, add_visualizer,
                                       add_wind, build_closed_loop, connect_external_wrench,
                                       make_allocator, make_encoders, make_estimator,
                                       make_external_sensors, make_faults, make_plant,
                                       make_wind, motor_ports, plant_geometry, set_rest_state,
                                       set_sagging_rest_state, set_start_state)
from c4drake.build.controllers import (CONTROLLER_STEPS, STRAIGHT_ROPE_WEIGHT, controller_rope,
                                       controller_step, make_cascade, make_composite_controller,
                                       make_controller, make_joint_reference, resolved)

__all__ = ["CONTROLLER_STEPS", "STRAIGHT_ROPE_WEIGHT", "ClosedLoop", "add_allocator",
           "add_composite_torques", "add_control_loop", "add_controller", "add_drums",
           "add_estimator", "add_external_sensors", "add_faults", "add_logging", "add_plant",
           "add_sensors", "add_state_estimator", "add_trajectory", "add_visualizer", "add_wind",
           "build_closed_loop", "connect_external_wrench", "controller_rope", "controller_step",
           "make_allocator", "make_cascade", "make_composite_controller", "make_controller",
           "make_encoders", "make_estimator", "make_external_sensors", "make_faults",
           "make_joint_reference", "make_plant", "make_wind", "motor_ports", "plant_geometry",
           "resolved", "set_rest_state", "set_sagging_rest_state", "set_start_state"]
