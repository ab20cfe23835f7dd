# The handshake scene (paper §3, docs/affordances.md): wave to the robot (the left hand goes up out
# of both views), hold the right hand out toward the robot's hand and shake it, cross the hands in
# front of the chest while waiting, rub the nose (hand over the face).  Conventions: see tea.yaml.
name: handshake
description: a small robot arm on the desk that offers a handshake

objects:
  desk:
    kind: desk
    position: [0.0, -0.95, 0.72]
    parts:
      - {name: top, shape: box, size: [2.0, 1.3, 0.03], at: [0, 0, -0.015], colour: [0.65, 0.39, 0.20, 1]}
    affordances:
      support: {surfaces: [{size: [2.0, 1.3]}]}
  robot:
    kind: robot
    position: [-0.05, -0.95, 0.72]        # the centre of its base on the desk, facing the user (+Y)
    parts:
      - {name: base, shape: cylinder, size: [0.08, 0.08, 0.04], at: [0, 0, 0.02], colour: [0.3, 0.3, 0.35, 1]}
      - {name: column, shape: cylinder, size: [0.03, 0.03, 0.26], at: [0, 0, 0.17], colour: [0.8, 0.8, 0.85, 1]}
    affordances:
      handshake_agent: {offer: robot_hand, rest: [-0.05, -0.78, 0.90], shoulder: [0, 0, 0.30],
                        links: [0.24, 0.24], engage_m: 0.20, contact_m: 0.03, release_m: 0.12,
                        reach_speed: 0.35, retreat_speed: 0.25, shake_m: 0.03, lost_s: 1.0,
                        link_radius: 0.022, colour: [0.9, 0.55, 0.1, 1]}

places:
  robot_hand: [-0.12, -0.58, 0.98]        # where the robot offers its hand (where the hands meet)

studio:
  duration_s: 28.0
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
