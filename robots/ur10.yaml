name: ur10
description: "Universal Robots UR10 from example-robot-data (6 joints); collision capsules fitted to the URDF meshes"
erd: robots/ur_description/urdf/ur10_robot.urdf
srdf: robots/ur_description/srdf/ur5.srdf   # the UR5's: same link names and chain (adjacent pairs disabled)
frames:
  tcp: tool0
default_posture: [0.0, -1.2, 1.5, -1.9, -1.57, 0.0]
collision:
  from_urdf: true
