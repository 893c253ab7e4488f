schema: 1
name: arm4c_circle
description: >
  A robot from a bare URDF (robots/arm4c.urdf: mesh collision geometry only, base yaw and
  wrist roll continuous joints) draws a circle with its TCP (level 2) past a ball that
  link3 and link4 must keep clear of (collision avoidance on capsules fitted to the link
  meshes, level 1); a joint posture is level 3. Issue 14: any fixed-base URDF, collision
  bodies from the URDF, smooth paths.
robot:
  urdf: ../robots/arm4c.urdf     # no robots/*.yaml: all joints controlled, bodies fitted to the meshes
  q0: [0.0, 0.6, 0.9, 0.0]       # TCP at (0.728, 0, 0.666)
sim:
  dt: 0.001
  duration: 5.0
world:
  - name: ball
    kind: sphere
    radius: 0.05
    position: [0.45, 0.22, 0.80]
tasks:
  - name: ball_avoidance
    kind: collision
    links: [link3, link4]
    obstacles: [ball]
    activation: {start: 0.08, full: 0.03}    # [m]
    stiffness: 1000                          # [N/m]
    damping: 20                              # [Ns/m]
  - name: tcp
    kind: cartesian_position
    frame: tcp
    stiffness: 400
    damping: 30
    trajectory: {kind: circle, center: [0.578, 0.0, 0.666], radius: 0.15, plane: xy, period: 4.0, start: 0.5, ramp: 1.0}
  - name: posture
    kind: joint
    stiffness: 5
    damping: 1
    target: [0.0, 0.6, 0.9, 0.0]
projector:
  method: continuous
  weighting: dynamic
