# The real object of the turntable scene (paper §3.3, §4.3): a flat panel carrying two ArUco markers.
#
# Panel frame: origin at the panel's centre, x along its long side, y "up" on its face, z the normal
# out of the front face (the face with the markers, toward the cameras). Metres.
# Marker corners are listed in ArUco's order as seen from the front: top-left, top-right,
# bottom-right, bottom-left (top = panel +y).
#
# The panel's angle about its normal (what turns the virtual turntable): the angle, in degrees,
# counter-clockwise about the normal n (right-handed about n), from the horizontal direction
# h = normalise(Z_world x n) to the panel's x axis. When n is near vertical (panel lying flat),
# h falls back to world +X projected onto the panel plane.
dictionary: DICT_4X4_50
size: [0.24, 0.12]          # panel width (x) and height (y)
markers:
  - id: 3
    center: [-0.06, 0.0]    # in the panel plane (x, y)
    side: 0.08
  - id: 7
    center: [0.06, 0.0]
    side: 0.08
