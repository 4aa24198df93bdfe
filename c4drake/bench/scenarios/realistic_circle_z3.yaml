# The paper's circle (R = 15 m, period 60 s, layer z = 3 m, lower pulleys at h = 0 m), started on
# the path with a 10 s ramp-in, on the realistic plant: the default 8 mm 6x19 IWRC steel ropes as
# elastic catenaries with weight (plant.model: catenary) on winches (reels r = 0.1 m, 0.2 kg m^2),
# under the cascade controller (controller.kind: cascade): per-winch reel loops at 1 kHz on the
# encoders (20-bit: 0.6 um of cable a count), tracking the set-points of the inverse kinematics
# with sag (every 20 ms along the path, splined), under an outer task-space loop on the estimated
# pose (forward kinematics with sag of the encoders, read at 100 Hz, and the observer).
# t_min = 500 N keeps every cable within 0.25 m of its chord (at 100 N the far upper cables hang
# 6 m slack and their set-points jump). Reproduce: c4drake simulate diagrams/realistic_circle_z3.yaml
geometry:
  lower_pulley_heights: [0.0, 0.0, 0.0, 0.0]
plant:
  mass: 101.93679918450561   # weight 1000 N
  reel_radius: 0.1
  model: catenary
trajectory: !CircleTrajectory
  center: [0.0, 0.0, 3.0]
  radius: 15.0
  period: 60.0
  ramp_time: 10.0
controller:
  kind: cascade
  period: 0.001              # inner and outer loops sampled at 1 kHz
  cascade:
    inner_bandwidth: 50.0
    inner_damping: 1.0
    outer_kp: 0.5
    outer_ki: 0.5
    observer_bandwidth: 600.0
    setpoint_spacing: 0.02
allocator:
  t_min: 500.0
  t_max: 10000.0
sensors:
  encoders:
    counts_per_turn: 1048576.0   # 20-bit absolute encoder on the drum
    period: 0.001
estimator:
  source: estimate
  bandwidth: 20.0
  period: 0.01
simulator:
  integration_scheme: runge_kutta3
  accuracy: 1.0e-4
  max_step_size: 0.001
  use_error_control: true
duration: 70.0
log_period: 0.01
