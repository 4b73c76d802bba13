name: two_blocks
notes: >
  Two 4 cm blocks side by side on the base, for the behaviour tests: the structure frame's
  origin is the middle of the base's face, x into the structure, y along the face.
tile_types:
  block: {footprint: [[-0.02, -0.02], [0.02, -0.02], [0.02, 0.02], [-0.02, 0.02]], height: 0.04}
tiles:
  - {id: 1, type: block, position: [0.04, -0.02, 0.0], yaw: 0.0}
  - {id: 2, type: block, position: [0.04, 0.02, 0.0], yaw: 0.0}
