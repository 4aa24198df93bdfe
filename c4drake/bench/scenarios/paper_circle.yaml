# The paper's controller study (section 3.2, figures 9 and 10): a circle of radius 15 m centred on the
# frame axis at height z = 3 m, lower pulleys at h = 0 m, computed-torque control with
# zeta = 1, omega_n = 50 rad/s (k_p = omega_n^2, k_v = 2 zeta omega_n, eq. 25-27). The robot
# starts at rest at (50/3, 0, z), 1.67 m outside the circle; one lap takes 60 s.
geometry:
  lower_pulley_heights: [0.0, 0.0, 0.0, 0.0]
plant:
  mass: 101.93679918450561   # weight 1000 N
  reel_radius: 0.1
trajectory: !CircleTrajectory
  center: [0.0, 0.0, 3.0]
  radius: 15.0
  period: 60.0
controller:
  omega_n: 50.0
  zeta: 1.0
  period: 0.0                # continuous control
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
duration: 60.0
initial_position: [16.666666666666668, 0.0, 3.0]
log_period: 0.01
