schema: 1
name: panda_table
description: >
  Dietrich et al. 2012, Sec. IV-B, Fig. 10-11 on a Franka Panda: the TCP is commanded
  0.3 m straight down toward a table; table avoidance (repulsive potential on the
  distance hand/fingers/wrist - table) is level 1 and activates after about 0.25 m;
  the 6-DOF Cartesian impedance of the TCP is level 2, a joint posture level 3.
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
tasks:
  - name: table_avoidance
    kind: collision
    links: [panda_link7, panda_hand, panda_leftfinger, panda_rightfinger]
    obstacles: [table]
    activation: {start: 0.05, full: 0.02}    # [m] distance; active after 0.25 m of travel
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
        - {t: 3.5, value: [0.30687, 0.0, 0.18688, 3.14159, 0.0, 0.0]}   # 0.3 m down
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
