name: planar3
description: "Planar 3-DOF arm (Dietrich et al. 2012, Fig. 4), uniform rods: coupled inertia"
urdf: planar3.urdf
frames:
  tcp: tcp
default_posture: [0.3, 0.6, 0.6]
