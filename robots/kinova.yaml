name: kinova
description: "Kinova Jaco2 (j2s6s200) from example-robot-data: 6 joints, three of them continuous (unbounded; Pinocchio's cos/sin configuration); collision capsules fitted to the URDF meshes"
erd: robots/kinova_description/robots/kinova.urdf
srdf: robots/kinova_description/srdf/kinova.srdf
srdf_state: arm_up
frames:
  tcp: j2s6s200_end_effector
collision:
  from_urdf: true
