# A cable-suspended robot of the CoGiRo type: 8 cables from the top of a 15 m × 11 m × 6 m frame
# to a 1 m platform in the "crossed" arrangement chosen by Gouttefarde, Collard, Riehl and Baradat,
# "Geometry selection of a redundantly actuated cable-suspended parallel robot", IEEE
# Transactions on Robotics 31(2), 501-510, 2015. The numbers (anchors, platform points, mass,
# CoM, inertia about the CoM, force limits 100 N … 5000 N) are those of CASPR's CoGiRo model
# (github.com/darwinlau/CASPR, data/model_config/models/SCDM/spatial_manipulators/CoGiRo), which
# takes them from that paper; the reference point P is CASPR's joint origin, the centre of the
# platform's lower face. The paper's workspace figures could not be found to compare with (notebook 09,
# "Against the publications"). The trajectory is ours: a level circle of radius 1.5 m at z = 2 m.
geometry: !GenericRobot
  name: CoGiRo-type (Gouttefarde et al. 2015, via CASPR)
  anchors:
    - [-7.1775, -5.4361, 5.3911]
    - [-7.4594, -5.1504, 5.3999]
    - [-7.3911, 5.1940, 5.3976]
    - [-7.1026, 5.4753, 5.4094]
    - [7.2398, 5.3759, 5.4093]
    - [7.5208, 5.0851, 5.4200]
    - [7.4461, -5.2539, 5.3874]
    - [7.1608, -5.5342, 5.3973]
  attachments:
    - [0.5032, -0.4928, 0.0]
    - [-0.5097, 0.3508, 0.9976]
    - [-0.5032, -0.2700, 0.0]
    - [0.4960, 0.3561, 0.9996]
    - [-0.5032, 0.4928, 0.0]
    - [0.4998, -0.3404, 0.9991]
    - [0.5021, 0.2750, -0.0007]
    - [-0.5045, -0.3463, 0.9976]
  names: ["1", "2", "3", "4", "5", "6", "7", "8"]
  mass: 91.058
  com: [-0.034, -0.013, 0.264]
  inertia:
    - [36.598, -0.453, 3.012]
    - [-0.453, 35.982, -1.539]
    - [3.012, -1.539, 25.439]
  t_min: [100.0]
  t_max: [5000.0]
  box: [[-7.0, -5.0, 0.0], [7.0, 5.0, 4.4]]   # P below the pulleys, the platform clear of them
plant:
  reel_radius: 0.1
trajectory: !CircleTrajectory
  center: [0.0, 0.0, 2.0]
  radius: 1.5
  period: 20.0
  ramp_time: 2.0
controller:
  omega_n: 20.0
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
duration: 20.0
log_period: 0.01
