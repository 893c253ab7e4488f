schema: 1
name: slider_wall
description: >
  Dietrich et al. 2012, Fig. 2-3: a 1-DOF mass pulled toward a wall. The repulsive wall
  potential is level 1 (z = position, full activation at z = 0.8, N'_max = 5: the cubic
  transition starts at z = 0.5); a joint impedance pulling the mass to z = 1.2, behind
  the wall, is level 2. Sweep activation.n_max (2, 5, 20) to reproduce Fig. 3.
robot:
  name: slider
  q0: [0.0]
sim:
  dt: 0.001
  duration: 3.0
  gravity: [0, 0, 0]
tasks:
  - name: wall
    kind: joint_limit
    joint: x
    activation: {full: 0.8, n_max: 5, direction: increasing}
    stiffness: 200               # [N/m]
    damping: 20                  # [Ns/m]
  - name: pull
    kind: joint
    joints: [x]
    stiffness: 20                # [N/m]
    damping: 8                   # [Ns/m]
    target: [1.2]
projector:
  method: continuous
  weighting: dynamic
