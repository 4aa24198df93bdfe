# The paper's circle (centre (0, 0, 5) m, R = 15 m, lower pulleys at 3 m) on cables with mass: 8 mm
# 6x19 IWRC steel ropes (the catalogue's steel_6x19_iwrc_8mm) as quasi-static elastic catenaries on
# the winches (plant.model: catenary), allocated with the sagging model (allocator.cables:
# catenary, sampled at 20 Hz). The robot starts at rest on the path, in the sagging equilibrium;
# the desired point ramps in over 10 s. omega_n = 5 rad/s: on this plant the paper's computed
# torque is stable up to about 7 rad/s (notebook 08, "Cables with mass in the plant"); the paper's 50
# rad/s diverges.
geometry:
  lower_pulley_heights: [3.0, 3.0, 3.0, 3.0]
plant:
  mass: 101.93679918450561   # weight 1000 N
  model: catenary
  cable:
    rope: steel_6x19_iwrc_8mm
trajectory: !CircleTrajectory
  center: [0.0, 0.0, 5.0]
  radius: 15.0
  period: 60.0
  ramp_time: 10.0
controller:
  omega_n: 5.0
  zeta: 1.0
  period: 0.05
allocator:
  method: qp
  t_min: 200.0
  t_max: 10000.0
  cables: catenary
simulator:
  integration_scheme: runge_kutta3
  accuracy: 1.0e-5
  max_step_size: 0.05
  use_error_control: true
duration: 70.0
log_period: 0.05
