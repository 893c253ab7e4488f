schema: 1
name: planar4_floor
description: >
  Example plugin scenario: the planar 4-DOF arm of Dietrich et al. 2013 lowers its TCP
  toward a virtual floor (a plane_limit constraint at z = 0.60 m, level 1), with the TCP
  position task at level 2 commanded 0.5 m down (below the floor) and joint 1 at level 3.
robot:
  name: planar4
  q0: [0.400, -0.509, -1.658, 0.397]     # TCP at (0.84, 0.96) m
sim:
  dt: 0.001
  duration: 2.0
tasks:
  - name: floor
    kind: plane_limit
    frame: tcp
    normal: [0, 0, 1]
    point: [0, 0, 0.60]
    activation: {start: 0.10, full: 0.04}   # [m] above the plane
    stiffness: 2000                         # [N/m]
    damping: 40                             # [Ns/m]
  - name: tcp
    kind: cartesian_position
    frame: tcp
    axes: [x, z]
    stiffness: [1000, 1000]
    damping: [40, 40]
    trajectory:
      kind: min_jerk
      waypoints:
        - {t: 0.2, value: [0.84, 0.96]}
        - {t: 1.4, value: [0.84, 0.46]}
  - name: joint1
    kind: joint
    joints: [j1]
    stiffness: 200
    damping: 15
    target: [0.40]
projector:
  method: threshold
  weighting: dynamic
