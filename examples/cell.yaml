# A complete hardware cell configuration for bt-cable (`bt-run --backend hardware --cell`).
#
# Two UR5e on a shared base in front of an ARISTA 7050QX-32S: the chopstick arm on the
# left (+y), the gripper arm with the Robotiq 2F-85 and the RealSense D405 on the right.
# World frame: origin on the shared base between the arms, +x towards the switch, +z up.
# Quantities take units (5 cm, 30 deg, 10 cm/s); a bare number is SI (m, rad, s, N).
# Poses are {xyz: [x, y, z], rpy: [roll, pitch, yaw]} with R = Rz(yaw) Ry(pitch) Rx(roll).
# Check it with: bt-run trees/p4_empty.yaml --cell examples/cell.yaml --dry-run --scene small
bt_cable_cell: 1
name: example-dual-ur5e

arms:
  chopstick:
    host: 192.168.1.101            # controller IP (Settings > System > Network)
    # T_world_base from the base calibration (the controller's base frame in the world).
    base: {xyz: [0.0, 0.26, 0.0], rpy: [0, 0, 180 deg]}
    # T_flange_tcp: the chopstick tip with the prongs closed (hinge 6.8 cm + crank 2.5 cm
    # + prongs 12 cm along the flange z axis).
    tcp: {xyz: [0, 0, 21.3 cm]}
    frequency: 500 Hz              # servoJ stream and RTDE data rate (e-Series)
    safety:
      # The box the TCP must stay in (world frame): from the parked tools to just behind
      # the port face (the prongs enter the cable layer, never the switch).
      workspace_min: [0.10, -0.30, 0.0]
      workspace_max: [0.80, 0.55, 0.60]
      max_tcp_speed: 25 cm/s       # start a new cell at 5 cm/s (see the README)
      max_tcp_angular_speed: 60 deg/s
      max_joint_speed: 60 deg/s
      max_force: 60 N              # the sim's protective stop is at 150 N
      max_torque: 6 N*m
  gripper:
    host: 192.168.1.102
    base: {xyz: [0.0, -0.26, 0.0], rpy: [0, 0, 180 deg]}
    # T_flange_tcp: the front of the held transceiver (gripper body 10 cm + finger reach
    # 6.5 cm + module 7.24 cm).
    tcp: {xyz: [0, 0, 23.74 cm]}
    safety:
      workspace_min: [0.10, -0.55, 0.0]
      workspace_max: [0.80, 0.30, 0.60]
      max_tcp_speed: 25 cm/s
      max_tcp_angular_speed: 60 deg/s
      max_joint_speed: 60 deg/s
      max_force: 60 N
      max_torque: 6 N*m

gripper:                           # Robotiq 2F-85 through the URCap on the gripper arm
  host: 192.168.1.102              # the controller running the Robotiq URCap
  port: 63352                      # the URCap's gripper socket
  timeout: 1 s
  open_position: 0                 # register values at 85 mm and at closed fingers
  closed_position: 255             # (recalibrate with the URCap's calibration wizard)
  speed: 5 cm/s

chopstick:                         # the hinge's Dynamixel X-series servo via a U2D2
  port: /dev/ttyUSB0               # udev: a stable /dev/serial/by-id/... path is better
  baudrate: 1000000
  id: 1
  zero_position: 2048              # ticks with the prongs closed (read it, prongs closed)
  direction: 1                     # +1 if increasing ticks open the prongs
  min_angle: 0 deg
  max_angle: 90 deg
  max_speed: 3 rad/s
  prong_length: 12 cm

camera:                            # RealSense D405 on the gripper arm's wrist
  serial: "123456789012"           # rs-enumerate-devices; quote it (leading zeros)
  width: 640
  height: 480
  fps: 30
  depth: true                      # also stream depth (same size and rate), aligned to
                                   # colour, for AssessClutter's aim; false: colour only
  # Hand-eye calibration T_tool_camera (the optical frame: +z forward, +x right, +y
  # down) in the gripper arm's tool frame.
  tool_camera: {xyz: [0.0, -7 cm, -11.74 cm]}
  segmentation: segmentation_sim.yaml  # fitted on labelled images: beside this file, else
                                       # the model of that name shipped with bt-cable

task:
  switch_face_center: [0.72, 0.0, 0.32]  # centre of the port face (world) [m]
  target_port: 15                  # top row, middle
  port_state: empty                # or occupied (bt-run --port-state overrides)
  # port_pose: {xyz: [...], rpy: [...]}  # measured T_world_port, if it differs from
  #                                      # the nominal layout around switch_face_center
