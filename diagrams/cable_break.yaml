# A broken cable: the paper's circle (h = 0 m, z = 3 m, omega_n = 50 rad/s) started on the path
# with the ramp-in, and lower cable 5 snapping at t = 15 s. The allocator knows the cable is gone
# and distributes the wrench over the remaining eleven (the robot's actuation redundancy); it
# reports "infeasible" wherever eleven cables cannot do it.
geometry:
  lower_pulley_heights: [0.0, 0.0, 0.0, 0.0]
plant:
  mass: 101.93679918450561   # weight 1000 N
  reel_radius: 0.1
trajectory: !CircleTrajectory
  center: [0.0, 0.0, 3.0]
  radius: 15.0
  period: 60.0
  ramp_time: 10.0
controller:
  omega_n: 50.0
  zeta: 1.0
  period: 0.0
allocator:
  method: qp
  t_min: 0.0
  t_max: 10000.0
  saturation: scale
simulator:
  integration_scheme: runge_kutta3
  accuracy: 1.0e-4
  max_step_size: 0.1
  use_error_control: true
duration: 70.0
log_period: 0.01
faults:
  - {kind: cable_break, cable: "5", time: 15.0}
