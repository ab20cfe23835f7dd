# The tea scene (docs/design.md §7): take the teapot from the shelf on the right, pour over the cup, put the
# teapot back, take the cup (the left hand crosses over to it), drink (hand over the face), put it
# back.  World frame of docs/contracts.md: metres, +Z up, the performer faces -Y, own left is +X,
# table top z = 0.72, its front edge y = -0.30.  Keys: see kagami/studio/script.py
# (each key names the phase that starts at it; omitted channels hold).
name: tea
duration_s: 32.0

# The virtual objects the performer reaches for (the tea scene file should agree with these).
objects:
  shelf: {position: [-0.68, -0.18, 0.93], size: [0.24, 0.30, 0.02], note: "board top centre, right of the user"}
  teapot: {position: [-0.66, -0.18, 0.93], handle: [-0.62, -0.19, 1.00]}
  cup: {position: [-0.22, -0.45, 0.72], grasp: [-0.22, -0.44, 0.80]}
  pour_point: [-0.30, -0.42, 0.96]        # where the teapot hand holds the pot to pour into the cup

keys:
  - {t: 0.0, phase: rest, torso: {lean: 8, turn: 0, tilt: 0}, head: {yaw: 0, pitch: 10},
     left: {at: [0.20, -0.40, 0.765], palm: [0, 0, -1]}, right: {at: [-0.20, -0.40, 0.765], palm: [0, 0, -1]}}
  - {t: 2.0, phase: reach}
  # the right hand leaves the left camera's view (cam1) while it is at the shelf
  - {t: 3.6, phase: right_hand_out, torso: {turn: -12, tilt: -3}, head: {yaw: -25, pitch: 0},
     right: {at: [-0.62, -0.19, 1.00], palm: [1, 0, 0]}}
  - {t: 5.0, phase: grasp}
  - {t: 5.4, phase: carry}
  - {t: 7.2, phase: pour, torso: {turn: -6, tilt: 0}, head: {yaw: -12, pitch: 15},
     right: {at: [-0.30, -0.42, 0.96], palm: [1, 0, 0]}}
  - {t: 8.2, right: {at: [-0.30, -0.42, 0.95], palm: [0.5, 0, -0.85]}}
  - {t: 9.6, phase: carry, right: {at: [-0.30, -0.42, 0.96], palm: [1, 0, 0]}}
  - {t: 11.4, phase: right_hand_out, torso: {turn: -12, tilt: -3}, head: {yaw: -25, pitch: 0},
     right: {at: [-0.62, -0.19, 1.00]}}
  - {t: 12.8, phase: release}
  - {t: 14.6, phase: rest, torso: {turn: 0, tilt: 0}, head: {yaw: 0, pitch: 10},
     right: {at: [-0.12, -0.37, 0.765], palm: [0, 0, -1]}}
  - {t: 15.0, phase: reach}
  # the left hand crosses over to the cup on the right: left of the right hand in both views
  - {t: 16.8, phase: cross, torso: {lean: 15, turn: -18}, head: {yaw: -10, pitch: 15},
     left: {at: [-0.22, -0.44, 0.80], palm: [-1, 0, 0]}}
  - {t: 18.0, phase: lift}
  - {t: 19.6, phase: hand_over_face, torso: {lean: 4, turn: 0}, head: {yaw: 0, pitch: -8},
     left: {from: face, at: [0.0, -0.075, 0.015], palm: [-0.3, 1, 0]}}
  - {t: 21.4, phase: lower}
  - {t: 23.2, phase: cross, torso: {lean: 15, turn: -18}, head: {yaw: -10, pitch: 15},
     left: {at: [-0.22, -0.44, 0.80], palm: [-1, 0, 0]}}
  - {t: 24.4, phase: release}
  - {t: 26.4, phase: rest, torso: {lean: 8, turn: 0}, head: {yaw: 0, pitch: 10},
     left: {at: [0.20, -0.40, 0.765], palm: [0, 0, -1]}}
  - {t: 28.0, right: {at: [-0.20, -0.40, 0.765]}}
  - {t: 32.0}
