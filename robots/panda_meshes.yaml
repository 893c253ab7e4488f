name: panda_meshes
description: "Franka Emika Panda from example-robot-data with its mesh collision geometry (panda.urdf): 7 arm joints, fingers locked; bodies: capsules fitted to the meshes, or (a constraint's `geometry: convex`) the meshes' convex hulls"
erd: robots/panda_description/urdf/panda.urdf
srdf: robots/panda_description/srdf/panda.srdf
srdf_state: default
locked_joints: {panda_finger_joint1: 0.02, panda_finger_joint2: 0.02}
frames:
  tcp: panda_hand_tcp
  hand: panda_hand
collision:
  from_urdf: true
