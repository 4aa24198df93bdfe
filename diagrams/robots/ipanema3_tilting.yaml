# The IPAnema 3-type robot of ipanema3.yaml moving between waypoints while it tilts and turns:
# an orientation profile (roll-pitch-yaw at times, a C² spline, starting level) that computed
# torque tracks along with the position.
geometry: !GenericRobot
  name: IPAnema 3-type (Pott et al.; numbers of cdpyr's sample)
  anchors:
    - [-8.544, 5.463, 3.202]
    - [8.184, 5.692, 3.236]
    - [8.224, -5.492, 3.25]
    - [-8.491, -5.322, 3.221]
    - [-8.192, 5.648, -0.589]
    - [7.208, 6.463, -0.548]
    - [7.869, -5.557, -0.527]
    - [-8.27, -5.545, -0.582]
  attachments:
    - [-0.07, 0.648, -0.26]
    - [0.06, 0.648, -0.262]
    - [0.06, -0.651, -0.262]
    - [-0.07, -0.651, -0.26]
    - [-0.085, 0.748, 0.261]
    - [0.095, 0.749, 0.26]
    - [0.095, -0.745, 0.26]
    - [-0.085, -0.746, 0.261]
  mass: 25.0
  com: [0.0, 0.0, 0.0]
  inertia: [[5.226154, 0.0, 0.0], [0.0, 0.637352, 0.0], [0.0, 0.0, 4.723802]]
  t_min: [100.0]
  t_max: [3000.0]
  box: [[-7.5, -4.8, -0.2], [7.5, 4.8, 2.9]]
plant:
  reel_radius: 0.05
trajectory: !WaypointTrajectory
  times: [0.0, 3.0, 6.0, 9.0]
  positions: [[0.0, 0.0, 1.3], [2.0, 1.0, 1.5], [-1.0, 1.5, 1.2], [0.0, 0.0, 1.3]]
  interpolation: cubic
orientation:
  times: [0.0, 3.0, 6.0, 9.0]
  rpy: [[0.0, 0.0, 0.0], [0.15, -0.1, 0.3], [-0.1, 0.12, -0.2], [0.0, 0.0, 0.0]]
controller:
  omega_n: 30.0
  zeta: 1.0
  period: 0.0
allocator:
  method: qp
  saturation: scale
simulator:
  integration_scheme: runge_kutta3
  accuracy: 1.0e-6
  max_step_size: 0.1
  use_error_control: true
duration: 9.0
log_period: 0.01
