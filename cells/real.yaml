# yaml-language-server: $schema=../schema/cell.schema.json
# planrun cell file: the real bending cell (the source paper, section 3): a
# KUKA robot driven over Ethernet through KukaVarProxy, running
# krl/planrun_bend.src, and the supply unit (feed roller, clamp, cover,
# halogen lamp, cutter) on the CAN bus (frames: docs/can-frames.md).
#
# Before the first run, with the robot in AUTO/EXT and planrun_bend running:
#
#   planrun cell check cells/real.yaml
#
# connects to each part, reads its state (robot position and fault, the
# supply unit's status, the camera) and moves nothing. docs/operating.md
# has the set-up (CAN adapter, KukaVarProxy, the KRL program).
version: 1
name: real
kind: remote

# What the cell can safely do; plans beyond these are refused before
# anything moves. The lamp limit is also sent to the supply unit with every
# LAMP_ON (the unit's own cap).
limits:
  max_lamp_on_s: 8.0
  beta_deg: {min: -90.0, max: 90.0}
  alpha_deg: {min: -45.0, max: 45.0}
  l_mm: {min: 20.0, max: 250.0}
  length_mm: {min: 40.0, max: 300.0}

# The tape the supply unit is loaded with (cross-section, mm): a CAD shape's
# width must match it (`planrun geometry from-cad`); exported preforms have it.
tape: {width_mm: 30.0, thickness_mm: 0.25}

# Planned durations of the motions, s: each step's deadline is its planned
# duration plus the timeouts below. Measure them on the cell.
timing:
  feed_speed_mm_s: 100.0
  clamp_s: 0.5
  grip_s: 1.0
  bend_speed_deg_s: 30.0        # the bend's motion is stretched to the heating time
  release_s: 0.5
  measure_s: 1.5
  cut_s: 1.0
  return_s: 2.0

remote:
  robot:
    # KukaVarProxy on the controller's KLI (port 7000).
    address: "192.168.1.20:7000"
    # No clock variable: the cycle times are this computer's clock.
    clock_var: null
  can:
    # A local SocketCAN interface (bring it up first:
    # `ip link set can0 up type can bitrate 500000`). For a bus on another
    # machine, name its socketcand daemon instead:
    #   socketcand: "192.168.1.30:29536"
    socketcan: can0
    bus: can0                   # the bus socketcand opens (socketcand only)
  camera:
    # The stereo camera under the supply unit: two USB webcams (left,
    # right), grabbed together, measured with the calibration that
    # `planrun camera calibrate` wrote. `replay: DIR` instead of `devices`
    # replays recorded pairs (NNNN_left.png, NNNN_right.png) in order.
    stereo:
      devices: [/dev/video0, /dev/video2]
      calibration: cells/stereo-calibration.yml
      grabs: 4                  # pairs grabbed per specimen and averaged (1-16, devices only; a replay takes 1)
  timeouts:
    connect_s: 3.0              # opening a connection
    reply_s: 1.0                # one KukaVarProxy or camera reply
    ack_s: 1.0                  # a supply-unit ack, beyond the command's duration
    motion_margin_s: 5.0        # a robot motion, beyond its planned duration
    keepalive_period_s: 0.1     # the supply unit's keep-alive (the unit's timeout is 1 s)
