# The demo's "dual_arm" scene (hqp demo dual_arm) as a stack file; format: docs/stacks.md.
# Two Pandas facing each other: the master (right) arm tracks its target, the slave
# (left) keeps its pose relative to the master's hand, and the arms avoid each other.
hqp_stack: 1
name: dual_arm
description: Two Pandas, master and slave, avoiding each other (self collision).

robot:
  preset: dual_panda
  options: {spacing: 1.0}      # m between the two bases

tasks:
  joint limits:
    type: joint_limit
  self collision:
    type: self_collision       # pairs of the robot's own bodies (SRDF-filtered)
    d_safe: 0.05
    d_influence: 0.15
    gain: 0.5
  master:
    type: frame
    frame: right_panda_hand_tcp    # or $hand_frames[1]
    mode: pose
    gain: 2.0
    target: start              # the master's hand pose at q0
  slave:
    type: relative_frame
    frame: left_panda_hand_tcp
    root: right_panda_hand_tcp
    mode: pose
    gain: 2.0
    target: start              # the slave's hand in the master's hand frame at q0
  posture:
    type: posture
    target: start
    gain: 0.5

stack: "'self collision' / master / slave / posture << 'joint limits'"

presets:
  collision over tracking: "'self collision' / master / slave / posture << 'joint limits'"
  tracking over collision: "master / slave / 'self collision' / posture << 'joint limits'"
default_preset: collision over tracking

controller:
  backend: hqp
  dt: 0.01
  blend_time: 0.3

view:
  title: "Dual arm: master and slave"
  description: >-
    Drag the **master's** target (right arm). The left arm follows it at a fixed relative
    pose (*slave*; its wanted hand pose is the hollow marker); shrink the **hand gap** and
    the arms must avoid each other (*self collision*).
  camera: {position: [1.2, -2.15, 1.3], focus: [0.0, 0.0, 0.35], up: [0.0, 0.0, 1.0]}
  gizmos:
    - {task: master, rotations: true, scale: 0.2, label: master target}
  tracking: [master, slave]
  extra:                       # the demo's own keys
    units: {master: "m, rad", slave: "m, rad"}
    ghost: {order: tracking over collision}
