schema: 1
name: panda_wall
description: >
  A capsule parallel to a flat face (issue 14): the Panda TCP is commanded 0.25 m toward
  a vertical wall and then yawed back and forth while it presses; wall avoidance on
  link7 and the hand (capsules and their end spheres) is level 1 with a narrow band
  (full at 0.02 m, N'_max = 100: start at 0.035 m). The hand capsule lies parallel to
  the wall face and rotates through parallel twice, the case where the exact closest
  point jumps from one end of the capsule to the other.
robot:
  name: panda                    # q0: the SRDF `default` posture, TCP at (0.307, 0, 0.487)
sim:
  dt: 0.001
  duration: 6.0
world:
  - name: wall                   # vertical, its face at x = 0.52 m
    kind: box
    size: [0.05, 1.0, 1.0]
    position: [0.545, 0.0, 0.5]
tasks:
  - name: wall_avoidance
    kind: collision
    links: [panda_link7, panda_hand]
    obstacles: [wall]
    activation: {full: 0.02, n_max: 100}     # [m] distance; interval 1.5/N'_max = 0.015 m
    stiffness: 5000                          # [N/m]
    damping: 40                              # [Ns/m]
    # witness_band: 0.01                     # [m] default: smooth witnesses near parallel (0: exact, jumps)
  - name: tcp
    kind: cartesian_pose
    frame: tcp
    stiffness: [1000, 1000, 1000, 50, 50, 50]   # [N/m], [Nm/rad]
    damping: [60, 60, 60, 3, 3, 3]
    trajectory:
      kind: min_jerk
      waypoints:
        - {t: 0.5, value: [0.30687, 0.0, 0.48688, 3.14159, 0.0, 0.0]}
        - {t: 2.5, value: [0.55687, 0.0, 0.48688, 3.14159, 0.0, 0.0]}   # 0.25 m: into the wall
        - {t: 4.0, value: [0.55687, 0.0, 0.48688, 3.14159, 0.0, 0.4]}   # yaw through parallel
        - {t: 5.5, value: [0.55687, 0.0, 0.48688, 3.14159, 0.0, -0.4]}  # and back
  - name: posture
    kind: joint
    stiffness: 10
    damping: 2
    target: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
projector:
  method: continuous
  weighting: dynamic
metrics:
  torque_rate_limit: 1000        # [Nm/s] libfranka
