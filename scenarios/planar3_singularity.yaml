schema: 1
name: planar3_singularity
description: >
  Dietrich et al. 2012, Sec. IV-A (Fig. 4-7): planar 3-DOF arm; singularity avoidance
  (repulsive potential on the manipulability of the TCP Jacobian, N'_max = 30) is level 1,
  a Cartesian impedance that drives the TCP toward the stretched, singular configuration
  is level 2. The arm's rods couple the joint inertias.
robot:
  name: planar3
  q0: [0.3, 0.6, 0.6]
sim:
  dt: 0.001
  duration: 6.0
  gravity: [0, 0, -9.81]
tasks:
  - name: singularity
    kind: manipulability
    of: tcp                       # z = sqrt(det(J_tcp J_tcp^T))
    activation: {start: 0.15, n_max: 30, direction: decreasing}   # full at z = 0.10
    stiffness: 100
    damping: 5
  - name: tcp
    kind: cartesian_position
    frame: tcp
    axes: [x, z]
    stiffness: [1000, 1000]       # [N/m]
    damping: [30, 30]             # [Ns/m]
    trajectory:
      kind: min_jerk
      waypoints:
        - {t: 0.0, value: [-1.0382, 0.8238]}
        - {t: 3.0, value: [-0.45, 1.45]}     # just beyond reach (1.5 m): singular
projector:
  method: continuous
  weighting: dynamic
