# The demo's "humanoid" scene (hqp demo humanoid) as a stack file; format: docs/stacks.md.
# The Unitree G1 on a floating base: both feet held, the centre of mass kept over the
# support polygon, the right hand reaching for a target (the lecture's stability
# and tracking example).
hqp_stack: 1
name: humanoid
description: Unitree G1, feet held and CoM over the support polygon while a hand reaches.

robot:
  preset: humanoid             # alias g1: 29 DoF on a free-flyer base

tasks:
  joint limits:
    type: joint_limit
  left foot:
    type: frame
    frame: left_sole           # or $foot_frames[0]
    mode: pose
    gain: 5.0
    target: start
  right foot:
    type: frame
    frame: right_sole
    mode: pose
    gain: 5.0
    target: start
  support:
    type: support_polygon      # CoM ground projection inside the feet's hull
    vertices: start            # the contact points at q0
    margin: 0.02               # m
  tracking:
    type: frame
    frame: right_rubber_hand   # or $hand_frames[1]
    mode: position
    gain: 2.0
    target: {offset: [0.15, 0.0, 0.05], rotation: identity}   # 15 cm ahead, 5 cm up
  posture:
    type: posture
    target: start
    gain: 1.0

stack: "('left foot' + 'right foot') / support / tracking / posture << 'joint limits'"

presets:
  balance over tracking: "('left foot' + 'right foot') / support / tracking / posture << 'joint limits'"
  tracking over balance: "('left foot' + 'right foot') / tracking / support / posture << 'joint limits'"
default_preset: balance over tracking

controller:
  backend: hqp
  dt: 0.01
  blend_time: 0.3

view:
  title: "Humanoid: balance and reaching"
  description: >-
    Drag the **hand target** far forward or sideways. With *balance over tracking* the CoM
    (plumb line to the floor) stays inside the support polygon's margin (dashed) and the hand
    stops short; with *tracking over balance* it reaches and the CoM leaves the polygon (red).
  camera: {position: [1.7, -1.25, 1.2], focus: [0.1, 0.0, 0.55], up: [0.0, 0.0, 1.0]}
  gizmos:
    - {task: tracking, rotations: false, scale: 0.2, label: hand target}
  tracking: [tracking]
  extra:                       # the demo's own keys
    tolerances: {left foot: 0.001, right foot: 0.001}
    units: {left foot: "m, rad", right foot: "m, rad"}
    ghost: {order: tracking over balance}
