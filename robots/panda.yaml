name: panda
description: "Franka Emika Panda from example-robot-data: 7 arm joints, fingers locked; collision spheres and capsules of panda_collision.urdf"
erd: robots/panda_description/urdf/panda_collision.urdf
srdf: robots/panda_description/srdf/panda.srdf
srdf_state: default
locked_joints: {panda_finger_joint1: 0.02, panda_finger_joint2: 0.02}
frames:
  tcp: panda_hand_tcp
  hand: panda_hand
collision:
  from_urdf: true
