# A contour-crafting wall (paper section 1, figure 2): a 10 m x 6 m outline with corners rounded
# to 1 m, printed as a continuous helix of 2 layers of 5 cm at a nozzle speed of 0.2 m/s, from
# rest and back to rest (5 s ramps). The nozzle (CG 0.2 m below the centre: concrete in the
# hopper) is driven by a sampled computed-torque controller at 100 Hz with a zero-order hold;
# every cable keeps a pretension of at least 100 N.
geometry:
  lower_pulley_heights: [0.0, 0.0, 0.0, 0.0]
plant:
  mass: 101.93679918450561   # weight 1000 N
  cg_offset: [0.0, 0.0, -0.2]
  reel_radius: 0.1
trajectory: !ContourWallTrajectory
  center: [0.0, 0.0]
  length: 10.0
  width: 6.0
  corner_radius: 1.0
  nozzle_speed: 0.2
  layer_height: 0.05
  num_layers: 2
  base_height: 3.0
  ramp_time: 5.0
controller:
  omega_n: 20.0
  zeta: 1.0
  period: 0.01               # sampled control, 100 Hz
allocator:
  method: qp
  t_min: 100.0
  t_max: 10000.0
  saturation: scale
simulator:
  integration_scheme: runge_kutta3
  accuracy: 1.0e-4
  max_step_size: 0.1
  use_error_control: true
duration: null               # the build time of the trajectory
log_period: 0.05
