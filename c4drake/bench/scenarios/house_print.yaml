# Printing a toolpath (c4drake print TOOLPATH.gcode --scenario diagrams/house_print.yaml): the
# paper's end-effector (weight 1000 N, CG 0.2 m below the centre: concrete in the hopper) with a
# nozzle 0.3 m below the cube, driven by computed torque sampled at 1 kHz; every cable keeps a
# pretension of at least 100 N. The material pushes the nozzle up with 150 N at the nominal flow
# and the hose hangs 200 N on the top of the end-effector. The planned print replaces the
# trajectory; the lower pulleys are chosen per layer in 0 ... 10 m.
geometry:
  lower_pulley_heights: [0.0, 0.0, 0.0, 0.0]
plant:
  mass: 101.93679918450561   # weight 1000 N
  cg_offset: [0.0, 0.0, -0.2]
  reel_radius: 0.1
controller:
  omega_n: 20.0
  zeta: 1.0
  period: 0.001              # sampled control, 1 kHz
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
  tension_margin: 100.0
  clearance: 0.05
  pulley_height_range: [0.0, 10.0]
  pulley_height_step: 0.05
  sample_spacing: 0.25
  nozzle_reaction: [0.0, 0.0, 150.0]
  hose_weight: 200.0
  hose_attachment: [0.0, 0.0, 0.5]
