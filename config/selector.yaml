# The scene selector (docs/affordances.md, "Changing the scene by moving"): present in every scene,
# hidden until summoned.  Raise both hands above the face and hold them there `summon.hold_s`: a
# shelf of buttons, one per scene, appears in front of the chest; a hand kept still on a button for
# `press.dwell_s` switches to that scene.  Positions are metres, relative to the face where it was
# when the shelf was summoned (world axes: +X the user's left, -Y toward the cameras, +Z up), so a
# seated and a standing user both find it at hand.  Validated by schemas/selector_file.schema.json.
scenes: [tea, door, handshake, turntable]   # one button each, from the user's left to right
summon:
  above_face_m: 0.08        # both hands at least this high above the face point, metres
  hold_s: 1.0               # ... for this long without a break, seconds
open_s: 8.0                 # the shelf closes by itself after this long without a press, seconds
shelf:
  centre: [0.0, -0.28, -0.27]   # the shelf's centre from the face point, metres
  spacing_m: 0.24               # between button centres along X, metres
  button: [0.10, 0.02, 0.07]    # a button's box extents, metres
press:
  radius_m: 0.06            # a hand this close to a button's centre is on it, metres
  dwell_s: 1.0              # kept on it this long switches, seconds
  still_m: 0.03             # ... while its RMS spread over dwell_s stays under this, metres
colours:                    # each scene's button, RGBA 0..1 (the current scene's is greyed)
  tea: [0.60, 0.35, 0.10, 1.0]
  door: [0.80, 0.25, 0.20, 1.0]
  handshake: [0.20, 0.50, 0.85, 1.0]
  turntable: [0.25, 0.70, 0.35, 1.0]
# Studio tours (`kagami up --scenario <tour>`): the performer plays each scene's script, then
# summons the shelf and presses the next scene's button, by the gesture alone.  A visit may play an
# excerpt of the scene's script ({scene, from_s, until_s}: key times of that script, seconds).
tours:
  tour: [tea, door, handshake, turntable]
  # the first moments of each scene (what tests/affordance_engine/test_tour_pipeline.py runs):
  # the teapot taken (and still held at the switch), the door opened, the handshake, the disk engaged
  quick:
    - {scene: tea, until_s: 5.4}
    - {scene: door, until_s: 7.0}
    - {scene: handshake, from_s: 6.8, until_s: 13.2}
    - {scene: turntable, until_s: 6.0}
