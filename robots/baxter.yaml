name: baxter
description: "Rethink Baxter from example-robot-data: two 7-DOF arms (head and fingers locked); hand and wrist capsules for hand-to-hand distances"
erd: robots/baxter_description/urdf/baxter.urdf
srdf: robots/baxter_description/srdf/baxter_manipulation.srdf
locked_joints:
  head_pan: 0.0
  l_gripper_l_finger_joint: 0.0
  l_gripper_r_finger_joint: 0.0
  r_gripper_l_finger_joint: 0.0
  r_gripper_r_finger_joint: 0.0
frames:
  left_tcp: left_gripper
  right_tcp: right_gripper
# Rethink's "untucked" posture: hands in front of the torso, apart
default_posture: [-0.08, -1.0, -1.19, 1.94, 0.67, 1.03, -0.50, 0.08, -1.0, 1.19, 1.94, -0.67, 1.03, 0.50]
collision:
  bodies:
    - {name: left_hand, link: left_hand_link, capsule: {p0: [0, 0, -0.02], p1: [0, 0, 0.12], radius: 0.05}}
    - {name: left_wrist, link: left_lower_forearm, capsule: {p0: [0, 0, 0.0], p1: [0, 0, 0.25], radius: 0.055}}
    - {name: right_hand, link: right_hand_link, capsule: {p0: [0, 0, -0.02], p1: [0, 0, 0.12], radius: 0.05}}
    - {name: right_wrist, link: right_lower_forearm, capsule: {p0: [0, 0, 0.0], p1: [0, 0, 0.25], radius: 0.055}}
