"""The closed loop as a Drake Diagram, built from a scenario (`closed_loop`)."""

from c4drake.build.closed_loop import (STRAIGHT_ROPE_WEIGHT, ClosedLoop, add_cascade_loop,
                                       add_control_loop, add_sensors, add_state_estimator,
                                       build_closed_loop, controller_rope, make_allocator,
                                       make_cascade, make_composite_controller, make_controller,
                                       make_encoders, make_estimator, make_faults,
                                       make_joint_reference, make_plant, motor_ports,
                                       set_rest_state, set_sagging_rest_state, set_start_state)

__all__ = ["STRAIGHT_ROPE_WEIGHT", "ClosedLoop", "add_cascade_loop", "add_control_loop",
           "add_sensors", "add_state_estimator", "build_closed_loop", "controller_rope",
           "make_allocator", "make_cascade", "make_composite_controller", "make_controller",
           "make_encoders", "make_estimator", "make_faults", "make_joint_reference", "make_plant",
           "motor_ports", "set_rest_state", "set_sagging_rest_state", "set_start_state"]
