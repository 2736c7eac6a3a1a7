# The course's one-segment elbow model.
# The upper arm is ground, held horizontal (it points along -x from the elbow centre at the
# origin); the forearm with hand rotates about z in the sagittal (x-y) plane; gravity -y.
# elbow_flexion 0 = forearm horizontal (extended), positive = flexion against gravity.
# SI units throughout; angles may be written '30 deg', per-angle quantities '5 N*m/deg'.
# The same geometry and parameters as ../shared/models/elbow1dof_Thelen2003Muscle.osim.
name: elbow
description: Upper arm fixed horizontal, forearm + hand on a pin joint, one flexor, one extensor.
gravity: [0, -9.81, 0]

bodies:
  forearm:
    mass: 1.5                            # kg, forearm + hand
    mass_center: [0.16, 0, 0]            # m, in the forearm frame (x along the forearm)
    inertia: [0.0015, 0.015, 0.015, 0, 0, 0]  # kg m^2 about the centre of mass (Ixx Iyy Izz Ixy Ixz Iyz)

joints:
  elbow:
    type: pin
    parent: ground
    child: forearm
    location_in_parent: [0, 0, 0]
    location_in_child: [0, 0, 0]
    coordinate:
      name: elbow_flexion
      default_value: 0 deg
      range: [0 deg, 150 deg]

passive_forces:
  elbow_limit:                           # joint-limit springs with damping (OpenSim CoordinateLimitForce)
    type: coordinate_limit
    coordinate: elbow_flexion
    lower_limit: 5 deg
    upper_limit: 140 deg
    lower_stiffness: 5 N*m/deg
    upper_stiffness: 5 N*m/deg
    damping: 0.05 N*m*s/deg
    transition: 5 deg

muscle_defaults:
  curves: thelen2003                     # or {set: degroote2016, tendon_strain_at_one_norm_force: 0.049}
  formulation: fiber_length              # rigid_tendon | fiber_length | tendon_force
  activation:
    model: first_order                   # Thelen 2003 / Winters 1995; or 'smooth' (De Groote 2016)
    activation_time_constant: 0.015      # s
    deactivation_time_constant: 0.060    # s
    minimum_activation: 0.01
  max_contraction_velocity: 10           # optimal fiber lengths per second
  pennation_angle_at_optimal: 0 deg

muscles:
  flexor:                                # biceps-like
    max_isometric_force: 600             # N
    optimal_fiber_length: 0.14           # m
    tendon_slack_length: 0.14            # m
    path:
      - {body: ground, location: [-0.28, 0.02, 0]}    # origin on the upper arm
      - {body: forearm, location: [0.04, 0.008, 0]}   # insertion in front of the elbow
  extensor:                              # triceps-like
    max_isometric_force: 800
    optimal_fiber_length: 0.12
    tendon_slack_length: 0.16
    path:
      - {body: ground, location: [-0.28, -0.02, 0]}
      - {body: forearm, location: [-0.03, -0.01, 0]}  # olecranon, behind the elbow
