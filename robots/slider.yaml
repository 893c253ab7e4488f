name: slider
description: "1-DOF mass on a prismatic joint (Dietrich et al. 2012, Fig. 2)"
urdf: slider.urdf
frames:
  mass: mass
default_posture: [0.0]
