# The handshake scene (docs/design.md §7): wave to the robot (the left hand goes up out of both views), hold
# the right hand out toward the robot's hand and shake it, cross the hands in front of the chest
# while waiting, rub the nose (hand over the face).  Conventions: see tea.yaml.
name: handshake
duration_s: 28.0

objects:
  robot: {base: [-0.05, -0.95, 0.72], note: "a small robot on the desk, facing the user"}
  robot_hand: {position: [-0.12, -0.58, 0.98], note: "where the hands meet"}

keys:
  - {t: 0.0, phase: rest, torso: {lean: 6, turn: 0, tilt: 0}, head: {yaw: 0, pitch: 5},
     left: {at: [0.20, -0.40, 0.765], palm: [0, 0, -1]}, right: {at: [-0.20, -0.40, 0.765], palm: [0, 0, -1]}}
  - {t: 1.5, phase: raise}
  # waving hello: the left hand above the head, out of both cameras' views
  - {t: 3.0, phase: left_hand_out, torso: {tilt: -4}, head: {pitch: -5},
     left: {at: [0.30, -0.12, 1.50], palm: [0, -1, 0]}}
  - {t: 3.5, left: {at: [0.40, -0.12, 1.48]}}
  - {t: 4.0, left: {at: [0.24, -0.12, 1.50]}}
  - {t: 4.5, left: {at: [0.40, -0.12, 1.48]}}
  - {t: 5.0, left: {at: [0.30, -0.12, 1.50]}}
  - {t: 5.2, phase: lower}
  - {t: 6.8, phase: rest, torso: {tilt: 0}, head: {pitch: 5}, left: {at: [0.20, -0.40, 0.765], palm: [0, 0, -1]}}
  - {t: 7.5, phase: reach}
  - {t: 9.0, phase: handshake, torso: {lean: 12, turn: -4}, head: {pitch: 0},
     right: {at: [-0.12, -0.58, 0.98], palm: [1, 0, 0]}}
  - {t: 9.4, phase: shake, right: {at: [-0.12, -0.58, 1.02]}}
  - {t: 9.7, right: {at: [-0.12, -0.58, 0.95]}}
  - {t: 10.0, right: {at: [-0.12, -0.58, 1.02]}}
  - {t: 10.3, right: {at: [-0.12, -0.58, 0.95]}}
  - {t: 10.6, right: {at: [-0.12, -0.58, 1.02]}}
  - {t: 10.9, right: {at: [-0.12, -0.58, 0.98]}}
  - {t: 11.6, phase: release}
  - {t: 13.2, phase: rest, torso: {lean: 6, turn: 0}, head: {pitch: 5},
     right: {at: [-0.20, -0.40, 0.765], palm: [0, 0, -1]}}
  - {t: 14.0, phase: reach}
  # hands crossed at the wrists in front of the chest
  - {t: 15.6, phase: cross, torso: {lean: 4}, head: {pitch: 12},
     left: {at: [-0.10, -0.31, 0.90], palm: [0, 1, 0]}, right: {at: [0.10, -0.35, 0.88], palm: [0, 1, 0]}}
  - {t: 17.4, phase: uncross}
  - {t: 18.8, phase: rest, head: {pitch: 5},
     left: {at: [0.20, -0.40, 0.765], palm: [0, 0, -1]}, right: {at: [-0.20, -0.40, 0.765], palm: [0, 0, -1]}}
  - {t: 19.4, phase: reach}
  # rubbing the nose: the right hand in front of the face
  - {t: 20.8, phase: hand_over_face, head: {pitch: 0},
     right: {from: face, at: [0.0, -0.07, 0.01], palm: [0, 1, 0]}}
  - {t: 21.4, right: {from: face, at: [0.02, -0.07, 0.0]}}
  - {t: 22.0, right: {from: face, at: [-0.01, -0.07, 0.015]}}
  - {t: 22.6, phase: lower}
  - {t: 24.2, phase: rest, head: {pitch: 5}, right: {at: [-0.20, -0.40, 0.765], palm: [0, 0, -1]}}
  - {t: 28.0}
