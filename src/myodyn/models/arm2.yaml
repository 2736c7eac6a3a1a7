# Two segments: shoulder and elbow in the sagittal plane, mono- and biarticular muscles.
# Ground is the trunk; the humerus hangs from the shoulder along -y when shoulder_elevation = 0,
# the forearm continues along -y when elbow_flexion = 0; positive angles move the segments
# anteriorly and up. The same bodies, joints, muscles and limits as
# ../shared/models/arm2dof_Thelen2003Muscle.osim (an Arm26-like model; parameters after Arm26's,
# Holzbaur, Murray, Delp 2005). SI units; angles may be written '30 deg'.
name: arm2
description: Shoulder and elbow; triceps long head and biceps cross both joints.
gravity: [0, -9.81, 0]

bodies:
  humerus:
    mass: 1.86
    mass_center: [0, -0.165, 0]
    inertia: [0.0148, 0.0046, 0.0132, 0, 0, 0]
  forearm:                                  # forearm + hand
    mass: 1.5
    mass_center: [0, -0.16, 0]
    inertia: [0.015, 0.0015, 0.015, 0, 0, 0]

joints:
  shoulder:
    type: pin
    parent: ground
    child: humerus
    location_in_parent: [0, 0, 0]
    location_in_child: [0, 0, 0]
    coordinate: {name: shoulder_elevation, default_value: 0 deg, range: [-30 deg, 100 deg]}
  elbow:
    type: pin
    parent: humerus
    child: forearm
    location_in_parent: [0, -0.29, 0]
    location_in_child: [0, 0, 0]
    coordinate: {name: elbow_flexion, default_value: 0 deg, range: [0 deg, 150 deg]}

passive_forces:
  shoulder_limit:
    type: coordinate_limit
    coordinate: shoulder_elevation
    lower_limit: -20 deg
    upper_limit: 90 deg
    lower_stiffness: 5 N*m/deg
    upper_stiffness: 5 N*m/deg
    damping: 0.05 N*m*s/deg
    transition: 5 deg
  elbow_limit:
    type: coordinate_limit
    coordinate: elbow_flexion
    lower_limit: 5 deg
    upper_limit: 140 deg
    lower_stiffness: 5 N*m/deg
    upper_stiffness: 5 N*m/deg
    damping: 0.05 N*m*s/deg
    transition: 5 deg

muscle_defaults:
  curves: thelen2003
  formulation: fiber_length
  activation: {model: first_order, activation_time_constant: 0.015, deactivation_time_constant: 0.060, minimum_activation: 0.01}
  max_contraction_velocity: 10

muscles:
  TRIlong:                                  # crosses shoulder and elbow (extends both)
    max_isometric_force: 798.5
    optimal_fiber_length: 0.15
    tendon_slack_length: 0.151
    pennation_angle_at_optimal: 0.209
    path:
      - {body: ground, location: [-0.05, -0.03, 0]}
      - {body: humerus, location: [-0.025, -0.08, 0]}
      - {body: forearm, location: [-0.01, 0.03, 0]}
  TRIlat:
    max_isometric_force: 624.3
    optimal_fiber_length: 0.1138
    tendon_slack_length: 0.0702
    pennation_angle_at_optimal: 0.157
    path:
      - {body: humerus, location: [-0.015, -0.11, 0]}
      - {body: forearm, location: [-0.01, 0.03, 0]}
  TRImed:
    max_isometric_force: 624.3
    optimal_fiber_length: 0.1138
    tendon_slack_length: 0.0333
    pennation_angle_at_optimal: 0.157
    path:
      - {body: humerus, location: [-0.01, -0.15, 0]}
      - {body: forearm, location: [-0.012, 0.028, 0]}
  BIClong:                                  # crosses shoulder and elbow (flexes both)
    max_isometric_force: 624.3
    optimal_fiber_length: 0.15
    tendon_slack_length: 0.1609
    path:
      - {body: ground, location: [0.03, 0.035, 0]}
      - {body: humerus, location: [0.03, -0.06, 0]}
      - {body: forearm, location: [0.008, -0.045, 0]}
  BICshort:
    max_isometric_force: 435.56
    optimal_fiber_length: 0.15
    tendon_slack_length: 0.147
    path:
      - {body: ground, location: [0.045, 0.03, 0]}
      - {body: humerus, location: [0.035, -0.08, 0]}
      - {body: forearm, location: [0.01, -0.042, 0]}
  BRA:
    max_isometric_force: 987.26
    optimal_fiber_length: 0.0858
    tendon_slack_length: 0.0373
    path:
      - {body: humerus, location: [0.02, -0.17, 0]}
      - {body: forearm, location: [0.006, -0.032, 0]}
