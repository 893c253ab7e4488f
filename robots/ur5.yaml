name: ur5
description: "Universal Robots UR5 from example-robot-data (6 joints); capsules along the links for distances"
erd: robots/ur_description/urdf/ur5_robot.urdf
srdf: robots/ur_description/srdf/ur5.srdf
frames:
  tcp: tool0
default_posture: [0.0, -1.2, 1.5, -1.9, -1.57, 0.0]
collision:
  bodies:
    - {name: upper_arm, link: upper_arm_link, capsule: {p0: [0, 0, 0.0], p1: [0, 0, 0.425], radius: 0.06}}
    - {name: forearm, link: forearm_link, capsule: {p0: [0, 0, 0.0], p1: [0, 0, 0.392], radius: 0.05}}
    - {name: wrist, link: wrist_3_link, sphere: {center: [0, 0, 0], radius: 0.05}}
