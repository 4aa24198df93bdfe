# The paper's circle (h = 0 m, z = 3 m, omega_n = 50 rad/s) with the fix for its start transient:
# the robot starts at rest on the path and the desired point accelerates smoothly to the nominal
# rate over ramp_time (a quintic blend), so every command stays within the 10 kN limit.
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
