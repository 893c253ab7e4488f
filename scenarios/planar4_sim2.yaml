schema: 1
name: planar4_sim2
description: >
  Dietrich, Ott, Albu-Schaeffer 2013, Sec. VII-A, simulation 2 (Table I and II):
  planar 4-DOF arm, three levels (TCP x/z, TCP rotation, joint 1), low damping (stability proof).
  The paper's y axis (up) is our z axis; angles are counter-clockwise positive.
robot:
  name: planar4
  # Table I: TCP (0.84, 0.96) m, sum of angles -1.37 rad, q1 = 0.40 rad. Of the two
  # elbow branches this is the one whose errors converge within 0.5 s (seed notes).
  q0: [0.400, -0.509, -1.658, 0.397]
sim:
  dt: 0.001
  duration: 3.0
  gravity: [0, 0, -9.81]
tasks:
  - name: tcp
    kind: cartesian_position
    frame: tcp
    axes: [x, z]
    stiffness: [500, 500]       # K_1 [N/m]
    damping: [30, 30]           # D_1 [Ns/m]
    target: [0.90, 0.80]
  - name: rotation
    kind: cartesian_orientation
    frame: tcp
    axes: [ry]
    stiffness: 600              # K_2 [Nm/rad]
    damping: 1.5                # D_2 [Nms/rad]
    # sum of angles -1.57 rad: the joints turn about -y, so the TCP pitch is +1.57
    target: [0.0, 1.57, 0.0]    # roll, pitch, yaw [rad]
  - name: joint1
    kind: joint
    joints: [j1]
    stiffness: 600              # K_3 [Nm/rad]
    damping: 1.5                # D_3 [Nms/rad]
    target: [0.35]
projector:
  method: continuous
  weighting: dynamic
controller:
  coriolis_compensation: true   # tau_mu, 2013 eq. (22)
metrics:
  settle_tol: 1.0e-3
