# The door scene (docs/design.md §7): a cabinet ahead-left on the desk with a door hinged about a vertical
# axis; the left hand takes the knob and opens the door along its arc to 100 degrees, reaches
# inside, takes an object out, puts it on the desk, then closes the door.  Conventions: see tea.yaml.
name: door
duration_s: 30.0

objects:
  cabinet: {position: [0.31, -0.67, 0.72], size: [0.30, 0.30, 0.42], note: "box on the desk; front face at y = -0.52"}
  door:
    hinge: [0.45, -0.52, 0.93]     # hinge axis (vertical) at knob height
    width: 0.28
    height: 0.40
    knob_radius: 0.25              # knob distance from the hinge axis
    knob_standoff: 0.02            # knob sticks out of the door's outer face
    closed_dir: [-1.0, 0.0, 0.0]   # from the hinge along the closed door
    opens_toward: [0.0, 1.0, 0.0]  # the closed door's outer normal (toward the user)
    range_deg: [0, 160]
  inside_object: {position: [0.30, -0.62, 0.80], note: "a box inside the cabinet"}
  put_down: [0.06, -0.42, 0.78]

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
