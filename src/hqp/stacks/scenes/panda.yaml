# The demo's "panda" scene (hqp demo panda) as a stack file; format: docs/stacks.md.
# The Franka Panda tracks a pose target while two spheres are kept 5 cm from its
# links, under its joint limits; the presets swap obstacle and tracking (lecture 4).
hqp_stack: 1
name: panda
description: Panda tracking a pose target with obstacle spheres, the lecture's priority swap.

robot:
  preset: panda                # hqp.robots.load("panda"): 7 DoF, capsule geometry

obstacles:
  obstacle 1: {shape: sphere, radius: 0.07, position: [0.50, 0.30, 0.50]}
  obstacle 2: {shape: sphere, radius: 0.07, position: [0.45, -0.30, 0.30]}

tasks:
  joint limits:
    type: joint_limit          # position and velocity limits over each control period
  obstacles:
    type: obstacle_limit       # one velocity damper per close (body, obstacle) pair
    obstacles: [obstacle 1, obstacle 2]
    d_safe: 0.05               # m
    d_influence: 0.15          # m
    gain: 0.5                  # m/s
  tracking:
    type: frame
    frame: panda_hand_tcp      # or $ee_frame
    mode: pose
    gain: 2.0                  # 1/s
    target: {position: [0.45, 0.0, 0.40], rotation: start}   # the hand's rotation at q0
  posture:
    type: posture
    target: start              # the robot's q0
    gain: 0.5

# Joint limits hold for every level; then obstacles, tracking, posture.
stack: "obstacles / tracking / posture << 'joint limits'"

presets:
  obstacle over tracking: "obstacles / tracking / posture << 'joint limits'"
  tracking over obstacle: "tracking / obstacles / posture << 'joint limits'"
default_preset: obstacle over tracking

controller:
  backend: hqp
  dt: 0.01                     # s (100 Hz)
  blend_time: 0.3              # s, for priority switches

view:
  title: "Panda: tracking and obstacles"
  description: >-
    Drag the **target** gizmo at the hand and the violet **obstacles**. Swap *obstacle over
    tracking* / *tracking over obstacle*: the readouts say which task is met and which gave
    way. The shells show `d_safe` (red) and `d_influence` (amber).
  camera: {position: [1.55, -1.05, 0.95], focus: [0.35, 0.0, 0.38], up: [0.0, 0.0, 1.0]}
  gizmos:
    - {task: tracking, rotations: true, scale: 0.2, label: target}
  tracking: [tracking]
  spawn:
    - [0.50, 0.30, 0.50]
    - [0.45, -0.30, 0.30]
    - [0.30, 0.25, 0.80]
    - [0.65, 0.00, 0.15]
    - [0.20, -0.35, 0.55]
    - [0.40, 0.05, 0.85]
    - [0.15, 0.40, 0.35]
  obstacle_radius: 0.07
  extra:                       # the demo's own keys
    units: {tracking: "m, rad"}
    ghost: {backend: successive}
