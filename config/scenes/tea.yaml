# The tea scene (paper §3, docs/affordances.md): take the teapot from the shelf on the right, pour
# into the cup, put the teapot back, take the cup (the left hand crosses over to it), drink (hand
# over the face), put it back.  One file: the objects with their affordances (what the affordance
# engine steps and publishes on `scene`) and the synthetic studio's script (`studio:`), so an object
# is defined once.  World frame of docs/contracts.md: metres, +Z up, the performer faces -Y, own
# left is +X, table top z = 0.72, its front edge y = -0.30.  Colours RGBA 0..1.
name: tea
description: teapot, cup, pour, drink, shelves

objects:
  desk:
    kind: desk
    position: [0.0, -0.95, 0.72]          # centre of the top
    parts:
      - {name: top, shape: box, size: [2.0, 1.3, 0.03], at: [0, 0, -0.015], colour: [0.65, 0.39, 0.20, 1]}
    affordances:
      support: {surfaces: [{size: [2.0, 1.3]}]}
  shelf:
    kind: shelf
    position: [-0.68, -0.18, 0.93]        # centre of the board's top, right of the user
    parts:
      - {name: board, shape: box, size: [0.24, 0.30, 0.02], at: [0, 0, -0.01], colour: [0.63, 0.44, 0.27, 1]}
      - {name: post, shape: cylinder, size: [0.015, 0.015, 0.91], at: [0, 0.12, -0.475], colour: [0.4, 0.4, 0.42, 1]}
    affordances:
      support: {surfaces: [{size: [0.24, 0.30]}]}
  teapot:
    kind: teapot
    position: [-0.66, -0.18, 0.93]        # centre of its base, on the shelf
    parts:
      - {name: body, shape: sphere, size: [0.055, 0.055, 0.05], at: [-0.03, 0, 0.05], colour: [0.85, 0.85, 0.9, 1]}
      - {name: lid, shape: cylinder, size: [0.025, 0.025, 0.015], at: [-0.03, 0, 0.105], colour: [0.7, 0.7, 0.8, 1]}
      - {name: spout, shape: cylinder, size: [0.01, 0.01, 0.08], at: [-0.10, 0, 0.075],
         rotation: [0.8660254, 0, -0.5, 0], colour: [0.85, 0.85, 0.9, 1]}
      - {name: handle, shape: box, size: [0.015, 0.02, 0.07], at: [0.035, -0.01, 0.065], colour: [0.5, 0.3, 0.2, 1]}
    affordances:
      graspable: {grasp: [0.04, -0.01, 0.07], reach_radius: 0.03, dwell_s: 0.3, posture: grasp, home_snap_m: 0.08}
      pourable: {into: [cup], pour_radius: 0.12, height_range: [0.08, 0.40], tilt_rate_deg_s: 90,
                 max_tilt_deg: 70, tilt_threshold_deg: 45, flow_rate: 0.3}
  cup:
    kind: cup
    position: [-0.22, -0.45, 0.72]        # centre of its base, on the desk
    parts:
      - {name: wall, shape: cylinder, size: [0.04, 0.04, 0.09], at: [0, 0, 0.045], colour: [0.95, 0.95, 0.95, 0.6]}
      - {name: tea, shape: cylinder, size: [0.036, 0.036, 0.001], at: [0, 0, 0.0055], colour: [0.6, 0.35, 0.1, 1]}
    affordances:
      graspable: {grasp: [0.0, 0.01, 0.08], reach_radius: 0.03, dwell_s: 0.3, posture: grasp, home_snap_m: 0.08}
      fillable: {level: 0.0, rim: 0.09, liquid: {radius: 0.036, bottom: 0.005, height: 0.08, colour: [0.6, 0.35, 0.1, 1]}}
      drinkable: {near_face_m: 0.13, dwell_s: 0.4, sip_rate: 0.3, rearm_m: 0.25, lost_near_m: 0.3}

places:
  pour_point: [-0.30, -0.42, 0.96]        # where the teapot hand holds the pot to pour into the cup

# The synthetic studio's script (kagami/studio/script.py): each key names the phase that starts at
# it; omitted channels hold.
studio:
  duration_s: 32.0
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
