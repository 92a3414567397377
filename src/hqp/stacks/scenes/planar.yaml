# The demo's "planar" scene (hqp demo planar) as a stack file; format: docs/stacks.md.
# The lecture's 2-D case: a redundant 4-link planar arm (links of 0.5 m, reach 2 m)
# tracks an x-y target beside an obstacle. The stack is written as a list of levels.
hqp_stack: 1
name: planar
description: The lecture's 2-D case, a redundant planar arm, a target and one obstacle.

robot:
  preset: planar
  options: {n: 4}              # hqp.robots.load("planar", n=4)

obstacles:
  obstacle 1: {shape: sphere, radius: 0.15, position: [1.36, 0.28, 0.0]}

tasks:
  joint limits:
    type: joint_limit
  obstacles:
    type: obstacle_limit
    obstacles: [obstacle 1]
    d_safe: 0.05
    d_influence: 0.3
    gain: 0.5
  tracking:
    type: frame
    frame: ee
    mode: position
    mask: [true, true, false]  # x and y only: the arm moves in the plane
    gain: 2.0
    target: {position: [1.56, 0.76, 0.0], rotation: identity}
  posture:
    type: posture
    target: start
    gain: 0.5

stack:                         # highest priority first; a level is a name or a list
  - joint limits
  - obstacles
  - tracking
  - posture

presets:
  obstacle over tracking: [[joint limits], [obstacles], [tracking], [posture]]
  tracking over obstacle: [[joint limits], [tracking], [obstacles], [posture]]
default_preset: obstacle over tracking

controller:
  backend: hqp
  dt: 0.01
  blend_time: 0.3

view:
  title: Planar 4-link arm (lecture 4)
  description: >-
    The lecture's 2-D case, seen from above. Put the target beside the obstacle and swap the
    priorities; pick backend **successive** and lower **α** for the soft blend
    `q̇ = J⁺ẋ + (I − αJ⁺J)φ̇`.
  camera: {position: [0.9, 0.24, 4.2], focus: [0.9, 0.24, 0.0], up: [0.0, 1.0, 0.0]}
  planar: true
  top_view: true
  gizmos:
    - {task: tracking, rotations: false, planar: true, scale: 0.35, label: target}
  tracking: [tracking]
  spawn:
    - [0.7, 1.1, 0.0]
    - [1.8, 0.2, 0.0]
  obstacle_radius: 0.12
  extra:                       # the demo's own keys
    ghost: {order: tracking over obstacle}
