# The turntable scene (paper §3.3, docs/affordances.md): both hands hold the marker panel
# (config/panel.yaml) in front of the chest, facing the cameras, and turn it like a steering wheel
# by +-60 degrees about its normal; the virtual disk on the desk turns with it.  Panel keys:
# position (centre, metres), angle (deg about the normal, panel.yaml convention), tilt (deg the
# normal leans back up toward the cameras).  Hands are placed in the panel's frame, gripping its
# short edges from behind.  Conventions: see tea.yaml.
name: turntable
description: a disk on the desk linked to the marker panel's angle

objects:
  desk:
    kind: desk
    position: [0.0, -0.95, 0.72]
    parts:
      - {name: top, shape: box, size: [2.0, 1.3, 0.03], at: [0, 0, -0.015], colour: [0.65, 0.39, 0.20, 1]}
    affordances:
      support: {surfaces: [{size: [2.0, 1.3]}]}
  turntable:
    kind: turntable
    position: [0.0, -0.75, 0.72]          # the disk's axis on the desk
    parts:
      - {name: disk, shape: cylinder, size: [0.15, 0.15, 0.02], at: [0, 0, 0.01], colour: [0.2, 0.45, 0.3, 1]}
      - {name: stripe, shape: box, size: [0.26, 0.03, 0.004], at: [0, 0, 0.022], colour: [0.95, 0.95, 0.9, 1]}
      - {name: figure, shape: box, size: [0.04, 0.04, 0.06], at: [0.09, 0, 0.05], colour: [0.85, 0.2, 0.2, 1]}
    affordances:
      turntable: {angle_deg: 0, gain: 1.0, grip_radius: 0.22, lost_s: 0.5}

places:
  panel_rest: [0.0, -0.40, 0.84]

studio:
  duration_s: 24.0
  keys:
    - {t: 0.0, phase: rest, torso: {lean: 8, turn: 0, tilt: 0}, head: {yaw: 0, pitch: 12},
       panel: {position: [0.0, -0.40, 0.86], angle: 0, tilt: 40},
       left: {from: panel, at: [0.14, 0.0, -0.015], palm: [-1, 0, 0], palm_from: panel},
       right: {from: panel, at: [-0.14, 0.0, -0.015], palm: [1, 0, 0], palm_from: panel}}
    - {t: 1.5, phase: raise}
    - {t: 3.0, phase: hold, panel: {position: [0.0, -0.40, 0.93], tilt: 30}, head: {pitch: 10}}
    - {t: 4.0, phase: turn_left}
    - {t: 6.0, phase: hold, panel: {angle: 60}, torso: {tilt: 3}}
    - {t: 7.0, phase: turn_right}
    - {t: 10.0, phase: hold, panel: {angle: -60}, torso: {tilt: -3}}
    - {t: 11.0, phase: turn_left}
    - {t: 12.5, phase: hold, panel: {angle: 30}, torso: {tilt: 1}}
    - {t: 13.5, phase: turn_right}
    - {t: 15.0, phase: hold, panel: {angle: -30}, torso: {tilt: -1}}
    - {t: 16.0, phase: turn_left}
    - {t: 17.5, phase: hold, panel: {angle: 0}, torso: {tilt: 0}}
    - {t: 19.0, phase: lower}
    - {t: 20.5, phase: rest, panel: {position: [0.0, -0.40, 0.86], tilt: 40}, head: {pitch: 12}}
    - {t: 24.0}
