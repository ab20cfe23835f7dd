# The upper-body skeleton of docs/design.md §4 and paper §2.2.
#
# World frame: right-handed, metres, +Z up, origin on the floor under the seated user's pelvis.
# The user faces -Y (toward the cameras and the desk); the person's own LEFT is +X, RIGHT is -X.
# Positions below are the rest pose of a seated person of `reference_height_m`; every length and
# position scales linearly with the user's height (configured, or estimated from the measured points).
reference_height_m: 1.70

joints:
  pelvis:         [0.00, 0.00, 0.55]
  spine:          [0.00, 0.00, 0.80]
  neck:           [0.00, 0.00, 1.08]
  head:           [0.00, 0.00, 1.22]   # centre of the skull
  left_shoulder:  [0.19, 0.00, 1.05]
  right_shoulder: [-0.19, 0.00, 1.05]
  left_elbow:     [0.21, 0.00, 0.76]
  right_elbow:    [-0.21, 0.00, 0.76]
  left_hand:      [0.22, -0.02, 0.49]  # palm centre, where the hand blob is
  right_hand:     [-0.22, -0.02, 0.49]

# Links of fixed length (the paper's stiff springs): [joint_a, joint_b, length_m].
# The lengths agree with the rest pose above to within a millimetre.
links:
  - [pelvis, spine, 0.250]
  - [spine, neck, 0.280]
  - [neck, head, 0.140]
  - [neck, left_shoulder, 0.192]
  - [neck, right_shoulder, 0.192]
  - [left_shoulder, left_elbow, 0.291]
  - [right_shoulder, right_elbow, 0.291]
  - [left_elbow, left_hand, 0.271]
  - [right_elbow, right_hand, 0.271]

# Measured points (docs/design.md §4): which joint each measurement pins, and its offset from that joint in
# the body frame (x: person's left, y: forward = the way the face looks, z: up), metres.
measured_points:
  face:       {joint: head, offset: [0.0, 0.095, -0.01]}   # the face blob, in front of the head
  left_hand:  {joint: left_hand, offset: [0.0, 0.0, 0.0]}
  right_hand: {joint: right_hand, offset: [0.0, 0.0, 0.0]}

# Body shapes (radii, metres, at the reference height) for drawing the performer and the avatar.
body:
  head_radii: [0.080, 0.095, 0.110]   # x, y, z semi-axes of the head ellipsoid
  neck_radius: 0.045
  torso_half_width: 0.17              # at the shoulders
  torso_half_depth: 0.11
  upper_arm_radius: 0.045
  forearm_radius: 0.038
  hand_radii: [0.045, 0.020, 0.060]   # palm ellipsoid: width, thickness, length
