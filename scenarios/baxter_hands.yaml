schema: 1
name: baxter_hands
description: >
  Dietrich et al. 2012, Sec. IV-B, Fig. 8-9 on Rethink Baxter: the right TCP (6-DOF
  Cartesian impedance, level 2) follows a trajectory that would drive it through the
  left hand; hand-to-hand self-collision avoidance is level 1; the left arm holds its
  posture (level 3, with a weak posture of the right arm).
robot:
  name: baxter                   # q0: Rethink's untucked posture, hands 0.37 m apart
sim:
  dt: 0.001
  duration: 8.0
tasks:
  - name: hands
    kind: self_collision
    links: [right_hand_link, right_lower_forearm]
    other: [left_hand_link, left_lower_forearm]
    activation: {start: 0.10, full: 0.04}    # [m]
    stiffness: 800                           # [N/m]
    damping: 30                              # [Ns/m]
  - name: right_tcp
    kind: cartesian_pose
    frame: right_tcp
    stiffness: [600, 600, 600, 30, 30, 30]
    damping: [40, 40, 40, 2, 2, 2]
    trajectory:
      kind: min_jerk
      waypoints:
        - {t: 0.5, value: [0.5797, -0.1833, 0.1137, -3.1113, 0.0472, -2.8583]}
        - {t: 3.5, value: [0.5797, 0.2500, 0.1137, -3.1113, 0.0472, -2.8583]}   # through the left hand
        - {t: 6.5, value: [0.5797, -0.1833, 0.1137, -3.1113, 0.0472, -2.8583]}
  - name: posture
    kind: joint
    stiffness: [100, 100, 100, 100, 50, 50, 50, 5, 5, 5, 5, 2, 2, 2]
    damping: [10, 10, 10, 10, 2, 2, 2, 1, 1, 1, 1, 0.3, 0.3, 0.3]
    target: [-0.08, -1.0, -1.19, 1.94, 0.67, 1.03, -0.50, 0.08, -1.0, 1.19, 1.94, -0.67, 1.03, 0.50]
projector:
  method: continuous
  weighting: dynamic
