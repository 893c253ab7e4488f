schema: 1
name: panda_joint_limit
description: >
  A joint end stop as a unilateral constraint (Dietrich et al. 2012, Sec. III-C: z is
  the joint angle): panda_joint1 gets a soft end stop at 0.5 rad (level 1) while the TCP
  position task (level 2) pulls the TCP around the base to an azimuth of 1.4 rad;
  posture is level 3.
robot:
  name: panda
sim:
  dt: 0.001
  duration: 5.0
tasks:
  - name: joint1_stop
    kind: joint_limit
    joint: panda_joint1
    activation: {start: 0.40, full: 0.50}    # [rad]
    stiffness: 100                           # [Nm/rad]
    damping: 10                              # [Nms/rad]
  - name: tcp
    kind: cartesian_position
    frame: tcp
    stiffness: 800
    damping: 50
    trajectory:
      kind: min_jerk
      waypoints:
        - {t: 0.5, value: [0.30687, 0.0, 0.48688]}
        - {t: 3.0, value: [0.05228, 0.30239, 0.48688]}   # same radius, azimuth 1.4 rad
  - name: posture
    kind: joint
    stiffness: 10
    damping: 2
    target: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
projector:
  method: continuous
  weighting: dynamic
