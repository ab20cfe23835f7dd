# The synthetic studio's look: light, sensor, performer colours and shapes, and the static room.
# World frame of docs/contracts.md (metres, +Z up, the performer faces -Y, own left is +X; table top
# z = 0.72, front edge y = -0.30).  Colours are BGR 0-255.  The clutter is skin-like on purpose:
# wood, beige and cardboard fall inside a fixed YCrCb skin rule (Cr 133-173, Cb 77-127); the wall is
# a light beige just outside it (its noisy pixels flicker in and out).
light:
  direction: [0.35, -0.55, 0.75]   # toward the light (world)
  ambient: 0.62
  diffuse: 0.38

sensor:
  noise_sigma: 3.0        # Gaussian, DN per channel
  noise_bank: 8           # noise images precomputed per camera, one picked per frame
  drift: 0.05             # global brightness drift, fraction (a slow sine over the script)
  blur: true              # a 3x3 box of optics blur before the noise

performer:
  height_m: 1.70
  colours:
    skin: [140, 170, 222]
    shirt: [150, 82, 42]
    collar: [118, 60, 32]
    hair: [30, 40, 58]
  face_radii: [0.062, 0.035, 0.082]   # face ellipsoid (x, depth, z) at the face point, metres
  sleeve_radii: {shoulder: 0.050, elbow: 0.044, wrist: 0.037}
  chest_radii: [0.17, 0.11, 0.20]
  belly_radii: [0.155, 0.115, 0.17]

room:
  planes:
    - {name: floor, axis: z, value: 0.0, colour: [92, 96, 100]}
    - {name: back_wall, axis: y, value: 0.95, colour: [200, 214, 218]}
    - {name: left_wall, axis: x, value: 1.9, colour: [192, 206, 210]}
    - {name: right_wall, axis: x, value: -1.9, colour: [192, 206, 210]}
  boxes:
    - {name: desk, min: [-1.0, -1.6, 0.69], max: [1.0, -0.30, 0.72], colour: [52, 100, 165], texture: wood}
    - {name: shelf_low, min: [-1.25, 0.62, 0.92], max: [-0.50, 0.95, 0.95], colour: [70, 112, 160], texture: wood}
    - {name: shelf_high, min: [-1.25, 0.62, 1.32], max: [-0.50, 0.95, 1.35], colour: [70, 112, 160], texture: wood}
    - {name: shelf_side, min: [-0.52, 0.62, 0.60], max: [-0.50, 0.95, 1.60], colour: [70, 112, 160], texture: wood}
    - {name: cardboard_box, min: [-1.05, 0.70, 0.95], max: [-0.75, 0.90, 1.15], colour: [105, 150, 192], texture: cardboard}
    - {name: wooden_box, min: [0.50, -0.52, 0.72], max: [0.66, -0.38, 0.82], colour: [60, 106, 168], texture: wood}
    - {name: poster, min: [0.35, 0.93, 1.05], max: [0.95, 0.95, 1.55], colour: [150, 70, 40]}
    - {name: poster_stripe, min: [0.35, 0.925, 1.25], max: [0.95, 0.935, 1.32], colour: [60, 60, 190]}
    - {name: binder, min: [-0.78, -0.76, 0.72], max: [-0.72, -0.52, 0.98], colour: [40, 120, 40]}
    - {name: side_cabinet, min: [0.75, 0.40, 0.0], max: [1.30, 0.90, 0.80], colour: [160, 160, 160]}
  cylinders:
    - {name: beige_mug, base: [-0.50, -0.52, 0.72], radius: 0.042, height: 0.10, colour: [165, 198, 226]}
    - {name: plant_pot, base: [1.0, 0.65, 0.80], radius: 0.09, height: 0.16, colour: [50, 60, 150]}
    - {name: plant, base: [1.0, 0.65, 0.96], radius: 0.13, height: 0.22, colour: [50, 130, 40]}
