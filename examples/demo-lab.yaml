# The lab of `m3lab demo` (docs/demo.md): section 6's testbed, two assembly robots and the scanning
# robot, laid out so that the robots' drives never cross. examples/lab.yaml is the plain two-robot
# example; this one differs where the simulated lab showed that it must (docs/demo.md, "Causes"):
# - every tile type has a cache on each assembly robot's side (a robot fetches from the cache of
#   the tile's type nearest its park pose: m3lab.runtime.placement.cache_for): m3-1 works on the +y
#   side, m3-2 on the -y side, as in the paper's Fig. 8 (robot 1's side is +y);
# - the caches of one side stand in a row 0.6 m apart, so the laser (a 0.8 m wide window) sees one
#   cache's face at a time, never two collinear ones as one long face; the rows stand outside the
#   scanning robot's patrol (a 1 m circle around the structure), and along x: the two generated
#   overhead cameras (a row along x, at most 5 m up) see 1.65 m either side of the middle in y;
# - the arm has no wrist roll: a tile keeps its yaw relative to the robot from the cache to the
#   structure, so each cache's tile lies turned as it is to be placed (`tile_yaw`);
# - start and park poses are 2.6 m apart; the structure's face is the one place both robots work at,
#   and its zone (face-front) is reserved: the other robot waits at its cache until it is free, and a
#   robot frees it only once it has backed away from the face (0.7 m toward its own side). The
#   scanning robot holds every face's zone while it patrols.
# With examples/lab.yaml (m3-1 starting 0.36 m from m3-2, both caches on one side) the World saw
# 4-7 collisions in the first 30 s of every demo.
# Every key is declared in m3lab/schema/lab.py (docs/config/lab.md): an unknown key or a wrong type is
# refused with the file, the line and the key. Poses are [x m, y m, yaw rad] on the floor (world frame)
# unless they say otherwise; relative paths are relative to this file.

cameras:                                  # the overhead cameras (m3lab localize --live)
  - name: north
    device: 0                             # a V4L2 index, a URL, a video file or an image pattern
    calibration: cams/north.yaml          # m3lab calibrate intrinsics / extrinsics writes it
    focus: 0                              # optional: fixed focus, driver units
    exposure: 150                         # optional: fixed exposure, driver units
  - name: south
    device: 1
    calibration: cams/south.yaml

robots:
  - id: m3-1                              # the one id every command, log and plot uses (--robot m3-1)
    role: assembly
    devices:                              # stable names from examples/udev/99-m3lab.rules
      create: {url: /dev/m3lab-create-1, model: create1}
      urg: {url: /dev/m3lab-urg-1, model: URG-04LX-UG01}
      arm:
        url: /dev/m3lab-arm-1             # the USB2Dynamixel of this robot's arm
        model: CrustCrawler Smart Arm (AX-12A)
        config: null                      # an arm config file (m3lab arm write-config); null: the public geometry
        geometry: CrustCrawler Smart Arm assembly guide, lengths measured 2026-03
    tag_id: 0                             # the tag36h11 on its base
    tag_size: 0.10                        # edge of the tag's black square, m
    tag_height: 0.42                      # the tag's plane above the floor, m
    T_base_tag: [[1, 0, 0, 0.05], [0, 1, 0, 0], [0, 0, 1, 0.42], [0, 0, 0, 1]]   # the tag on base_link
    mounts:
      laser: [0.12, 0.0, 0.0]             # the URG on base_link: x m, y m, yaw rad
    speeds: {drive_mps: 0.10, turn_radps: 0.5, arm_radps: 1.0}
    start_pose: [0.3, 2.3, 0.0]           # its own side (+y), 2.6 m from m3-2's

  - id: m3-2
    role: assembly
    devices:
      create: {url: /dev/m3lab-create-2}
      urg: {url: /dev/m3lab-urg-2}
      arm: {url: /dev/m3lab-arm-2}
    tag_id: 1
    tag_size: 0.10
    tag_height: 0.42
    T_base_tag: [[1, 0, 0, 0.05], [0, 1, 0, 0], [0, 0, 1, 0.42], [0, 0, 0, 1]]
    mounts:
      laser: [0.12, 0.0, 0.0]
    speeds: {drive_mps: 0.10, turn_radps: 0.5, arm_radps: 1.0}
    start_pose: [0.3, -0.3, 0.0]           # its own side (-y)

  - id: scanner                           # the scanning robot: a Create and a Kinect
    role: scanning
    devices:
      create: {url: /dev/m3lab-create-3}
      kinect: {url: "kinect://0"}         # or a fakenect recording directory
    tag_id: 2
    tag_size: 0.10
    tag_height: 0.62
    T_base_tag: [[1, 0, 0, 0.0], [0, 1, 0, 0], [0, 0, 1, 0.62], [0, 0, 0, 1]]
    mounts:
      kinect: {x_m: 0.10, y_m: 0.0, z_m: 0.55, pitch_rad: 0.5236}   # optical centre on base_link; pitch down
    speeds: {drive_mps: 0.15, turn_radps: 0.6}
    start_pose: [3.0, 1.0, 3.1416]        # behind the structure, away from both assembly robots' routes

caches:                                   # each robot's own, one of each of the testbed's five tile types
  # m3-1's row (+y side): front faces toward -y, the robot stands 0.45 m in front looking +y. A tile
  # taken by a robot looking at a cache and placed looking +x turns by pi relative to the cache:
  # tile_yaw pi puts it down at yaw 0.
  - {id: m3-1-long-rectangle, pose: [0.0, 2.6, -1.5708], tile_type: long_rectangle, approach: [0.0, 2.15, 1.5708], tile_yaw: 3.1416}
  - {id: m3-1-trapezoid, pose: [-0.6, 2.6, -1.5708], tile_type: trapezoid, approach: [-0.6, 2.15, 1.5708], tile_yaw: 3.1416}
  - {id: m3-1-octagon, pose: [-1.2, 2.6, -1.5708], tile_type: octagon, approach: [-1.2, 2.15, 1.5708], tile_yaw: 3.1416}
  - {id: m3-1-square, pose: [-1.8, 2.6, -1.5708], tile_type: square, approach: [-1.8, 2.15, 1.5708], tile_yaw: 3.1416}
  - {id: m3-1-triangle, pose: [-2.4, 2.6, -1.5708], tile_type: triangle, approach: [-2.4, 2.15, 1.5708], tile_yaw: 3.1416}
  # m3-2's row (-y side), front faces toward +y; its trapezoid (tile 7) is placed at yaw pi: tile_yaw 0
  - {id: m3-2-square, pose: [0.0, -0.6, 1.5708], tile_type: square, approach: [0.0, -0.15, -1.5708], tile_yaw: 3.1416}
  - {id: m3-2-trapezoid, pose: [-0.6, -0.6, 1.5708], tile_type: trapezoid, approach: [-0.6, -0.15, -1.5708], tile_yaw: 0.0}
  - {id: m3-2-octagon, pose: [-1.2, -0.6, 1.5708], tile_type: octagon, approach: [-1.2, -0.15, -1.5708], tile_yaw: 3.1416}
  - {id: m3-2-long-rectangle, pose: [-1.8, -0.6, 1.5708], tile_type: long_rectangle, approach: [-1.8, -0.15, -1.5708], tile_yaw: 3.1416}
  - {id: m3-2-triangle, pose: [-2.4, -0.6, 1.5708], tile_type: triangle, approach: [-2.4, -0.15, -1.5708], tile_yaw: 3.1416}

park_poses:                               # where `m3lab stop` sends each robot (and whose caches are nearest)
  m3-1: [0.3, 2.3, 0.0]
  m3-2: [0.3, -0.3, 0.0]
  scanner: [3.0, 1.0, 3.1416]

structure:
  file: testbed                           # a structure file (relative to this file) or a built-in name
  pose: [1.5, 1.0, 0.0]                   # the structure's origin on the floor

network:
  endpoints: [tcp/192.168.1.10:7447]      # Zenoh routers to connect to; [] for multicast discovery
  prefix: m3lab                           # every key starts with it: m3lab/<run>/..., m3lab/pose/<robot id>
  key_file: /etc/m3lab/lab.key            # the lab's HMAC key (never in the repository)

allow_motion: false                       # true lets m3lab move the devices (or M3LAB_ALLOW_MOTION=1)
motion_limits:                            # the drivers hold every command to these
  wheel_speed_mps: 0.3
  wheel_accel_mps2: 0.5
  arm_speed_radps: 1.5
