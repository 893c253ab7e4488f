schema: 1
name: ur5_singularity
description: >
  A UR5 TCP (6-DOF impedance, level 1) is driven out to the stretched-elbow singularity
  and back; a joint posture is level 2. Near the singularity the TCP Jacobian loses
  rank: the continuous method shapes A_des(sigma) per singular direction (Dietrich et
  al. 2012, Sec. III-E), the discontinuous one cancels sigma < epsilon, dls damps.
robot:
  name: ur5
sim:
  dt: 0.001
  duration: 6.0
tasks:
  - name: tcp
    kind: cartesian_pose
    frame: tcp
    stiffness: [1500, 1500, 1500, 60, 60, 60]
    damping: [80, 80, 80, 4, 4, 4]
    trajectory:
      kind: min_jerk
      waypoints:
        - {t: 0.5, value: [0.6257, 0.1092, 0.2899, -3.1124, 0.0008, -1.5708]}
        - {t: 2.5, value: [0.9800, 0.1092, 0.2899, -3.1124, 0.0008, -1.5708]}   # just past reach
        - {t: 4.5, value: [0.6257, 0.1092, 0.2899, -3.1124, 0.0008, -1.5708]}
  - name: posture
    kind: joint
    stiffness: 40
    damping: 4
    target: [0.0, -1.2, 1.5, -1.9, -1.57, 0.0]
projector:
  method: continuous
  weighting: dynamic
  singular: {start: 0.0, full: 0.3}    # a narrower band trades leak for torque rate (docs/findings.md)
