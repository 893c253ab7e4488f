name: planar4
description: "Planar 4-DOF arm of Dietrich et al. 2013 (Fig. 2), point masses"
urdf: planar4.urdf
frames:
  tcp: tcp
default_posture: [0.4, -0.509, -1.658, 0.397]
