# The door scene (paper §3, docs/affordances.md): a cabinet ahead-left on the desk with a door hinged
# about a vertical axis; the left hand takes the knob and opens the door along its arc (the user's
# hand goes on to 100 degrees, past the door's stop at 90: the avatar's hand stays on the knob), reaches
# inside, takes the parcel out, puts it on the desk, then closes the door.  Conventions: see tea.yaml.
name: door
description: a cabinet with a hinged door and an object inside

objects:
  desk:
    kind: desk
    position: [0.0, -0.95, 0.72]
    parts:
      - {name: top, shape: box, size: [2.0, 1.3, 0.03], at: [0, 0, -0.015], colour: [0.65, 0.39, 0.20, 1]}
    affordances:
      support: {surfaces: [{size: [2.0, 1.3]}]}
  cabinet:
    kind: cabinet
    position: [0.31, -0.67, 0.72]         # centre of its bottom; front face at y = -0.52
    parts:
      - {name: back, shape: box, size: [0.30, 0.02, 0.42], at: [0, -0.14, 0.21], colour: [0.55, 0.55, 0.6, 1]}
      - {name: left, shape: box, size: [0.02, 0.30, 0.42], at: [0.14, 0, 0.21], colour: [0.55, 0.55, 0.6, 1]}
      - {name: right, shape: box, size: [0.02, 0.30, 0.42], at: [-0.14, 0, 0.21], colour: [0.55, 0.55, 0.6, 1]}
      - {name: top, shape: box, size: [0.30, 0.30, 0.02], at: [0, 0, 0.41], colour: [0.55, 0.55, 0.6, 1]}
      - {name: plinth, shape: box, size: [0.26, 0.28, 0.08], at: [0, 0, 0.04], colour: [0.45, 0.45, 0.5, 1]}
    affordances:
      support: {surfaces: [{at: [0, 0, 0.08], size: [0.26, 0.28]}, {at: [0, 0, 0.42], size: [0.30, 0.30]}]}
  door:
    kind: door
    position: [0.45, -0.52, 0.93]         # the hinge axis (vertical) at knob height
    note: "object frame: x along the closed door away from the hinge, y up, z the outer normal"
    parts:
      - {name: panel, shape: box, size: [0.28, 0.40, 0.015], at: [0.14, 0, 0.0075], colour: [0.35, 0.5, 0.7, 1]}
      - {name: knob, shape: sphere, size: [0.015, 0.015, 0.015], at: [0.25, 0, 0.02], colour: [0.9, 0.8, 0.3, 1]}
    affordances:
      hinged: {closed_dir: [-1.0, 0.0, 0.0], opens_toward: [0.0, 1.0, 0.0], knob_radius: 0.25,
               knob_standoff: 0.02, grip_standoff: 0.03, range_deg: [0, 90], angle_deg: 0, open_deg: 60,
               engage_radius: 0.06, dwell_s: 0.25, disengage_m: 0.08, lost_s: 1.0, posture: grasp}
  parcel:
    kind: box
    position: [0.30, -0.62, 0.80]         # centre of its base, inside the cabinet on the plinth
    parts:
      - {name: box, shape: box, size: [0.10, 0.08, 0.04], at: [0, 0, 0.02], colour: [0.8, 0.25, 0.2, 1]}
    affordances:
      graspable: {grasp: [0.0, 0.02, 0.04], reach_radius: 0.04, dwell_s: 0.3, posture: grasp,
                  requires: {object: door, value: angle_deg, min: 60}}

places:
  put_down: [0.06, -0.42, 0.78]           # where the left hand puts the parcel down

studio:
  duration_s: 30.0
  keys:
    - {t: 0.0, phase: rest, torso: {lean: 8, turn: 0, tilt: 0}, head: {yaw: 0, pitch: 8}, door: {angle: 0},
       left: {at: [0.20, -0.40, 0.765], palm: [0, 0, -1]}, right: {at: [-0.20, -0.40, 0.765], palm: [0, 0, -1]}}
    - {t: 1.5, phase: reach}
    - {t: 3.2, phase: grasp, torso: {lean: 12, turn: 6}, head: {yaw: 12},
       left: {from: door, at: [0.0, 0.0, 0.03], palm: [0, 1, 0]}}
    - {t: 3.8, phase: open_door}
    - {t: 7.0, phase: release, door: {angle: 100}, torso: {lean: 6, turn: 14}, head: {yaw: 20}}
    - {t: 7.6, phase: reach_inside}
    - {t: 9.4, phase: take, torso: {lean: 16, turn: 10}, head: {yaw: 15, pitch: 15},
       left: {at: [0.30, -0.60, 0.84], palm: [0, 0, -1]}}
    - {t: 10.2, phase: carry}
    - {t: 12.0, phase: put_down, torso: {lean: 10, turn: 0}, head: {yaw: 0, pitch: 15},
       left: {at: [0.06, -0.42, 0.78]}}
    - {t: 12.8, phase: rest}
    - {t: 14.4, head: {pitch: 8}, left: {at: [0.20, -0.40, 0.765]}}
    # the right hand idles meanwhile; the left hand goes back to close the door
    - {t: 16.0, phase: reach}
    - {t: 18.0, phase: grasp, torso: {lean: 6, turn: 14}, head: {yaw: 20},
       left: {from: door, at: [0.0, 0.0, 0.03], palm: [-1, 0, 0]}}
    - {t: 18.6, phase: close_door}
    - {t: 21.8, phase: release, door: {angle: 0}, torso: {lean: 12, turn: 6}, head: {yaw: 12},
       left: {from: door, at: [0.0, 0.0, 0.03], palm: [0, 1, 0]}}
    - {t: 22.4, phase: rest}
    - {t: 24.4, torso: {lean: 8, turn: 0}, head: {yaw: 0, pitch: 8}, left: {at: [0.20, -0.40, 0.765], palm: [0, 0, -1]}}
    - {t: 30.0}
