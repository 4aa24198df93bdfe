# Printing a toolpath on the realistic plant (c4drake print TOOLPATH.gcode --scenario
# diagrams/house_print_realistic.yaml): house_print.yaml's end-effector, nozzle, loads and
# pulley range, on elastic cables and winches (8 mm steel rope, 2 % damping, reels of
# 0.2 kg m^2) under the gain-scheduled LQR sampled at 1 kHz (LQR gains on a 9 x 9 grid over
# the frame at each layer's height, designed per layer for its pulley height, with computed
# torque's inverse-optimal weights at omega_n = 20 rad/s, zeta = 1). Computed torque at this
# gain is unstable on elastic cables. The travel's acceleration is capped at 2 m/s^2: the
# time-optimal travel of the rigid plan (up to 28 m/s^2) makes cables go slack and the loop
# diverge on this plant (it does at 10 m/s^2).
geometry:
  lower_pulley_heights: [0.0, 0.0, 0.0, 0.0]
plant:
  mass: 101.93679918450561   # weight 1000 N
  cg_offset: [0.0, 0.0, -0.2]
  reel_radius: 0.1
  model: elastic
controller:
  kind: lqr_scheduled
  omega_n: 20.0
  zeta: 1.0
  period: 0.001              # sampled control, 1 kHz
  schedule:
    grid: 9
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
log_period: 0.05
printing:
  nozzle_offset: [0.0, 0.0, -0.8]
  origin_offset: [0.0, 0.0, 0.0]
  bead_width: 0.06
  max_acceleration: 1.0
  max_jerk: 5.0
  blend_radius: 0.05
  travel_speed: 2.0
  travel_acceleration: 2.0
  tension_margin: 100.0
  clearance: 0.05
  pulley_height_range: [0.0, 10.0]
  pulley_height_step: 0.05
  sample_spacing: 0.25
  nozzle_reaction: [0.0, 0.0, 150.0]
  hose_weight: 200.0
  hose_attachment: [0.0, 0.0, 0.5]
