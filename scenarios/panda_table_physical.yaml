schema: 1
name: panda_table_physical
description: >
  panda_table with a table the plant can touch (physical: true): the TCP is commanded
  0.35 m straight down, 35 mm into the table top; table avoidance on hand, fingers and
  wrist is level 1 (start 0.05 m, full 0.02 m), the 6-DOF Cartesian impedance of the TCP
  level 2, a joint posture level 3. With the avoidance the plant reports no contact; with
  the avoidance on the wrist only (the suite's panda_table_physical_wrist_only) the
  fingers press on the table while the constraint's own distance stays positive.
robot:
  name: panda                    # q0: the SRDF `default` posture, TCP at z = 0.487 m
sim:
  dt: 0.001
  duration: 5.0
world:
  - name: table                  # top surface at z = 0.172 m: 0.30 m below the fingertips
    kind: box
    size: [0.6, 0.8, 0.05]
    position: [0.45, 0.0, 0.147]
    physical: true               # PyBullet collides the robot's collision geometry with it
tasks:
  - name: table_avoidance
    kind: collision
    links: [panda_link7, panda_hand, panda_leftfinger, panda_rightfinger]
    obstacles: [table]
    activation: {start: 0.05, full: 0.02}    # [m] distance
    stiffness: 2000                          # [N/m]
    damping: 40                              # [Ns/m]
  - name: tcp
    kind: cartesian_pose
    frame: tcp
    stiffness: [1000, 1000, 1000, 50, 50, 50]   # [N/m], [Nm/rad]
    damping: [60, 60, 60, 3, 3, 3]
    trajectory:
      kind: min_jerk
      waypoints:
        - {t: 0.5, value: [0.30687, 0.0, 0.48688, 3.14159, 0.0, 0.0]}
        - {t: 3.5, value: [0.30687, 0.0, 0.13688, 3.14159, 0.0, 0.0]}   # 0.35 m down: 35 mm into the table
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
