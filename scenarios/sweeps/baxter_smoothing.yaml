sweep: 1
name: baxter_smoothing
description: >
  Issue 14: the default `smoothing` (the soft minimum's kappa over body pairs) re-examined
  on baxter_hands.yaml (four hand/forearm capsule pairs, continuous projector): the hard
  minimum (0) alternates between pairs; a larger kappa lowers z below the true minimum
  distance (at most kappa log 4 plus the witness band's 2.5 mm) and blends in more pairs
  (the numbers of README and docs/findings.md).
scenarios: [../baxter_hands.yaml]
methods: [continuous]
grid:
  tasks.hands.smoothing: [0, 0.0005, 0.001, 0.002, 0.005, 0.01]
figures:
  metrics:
    - torque_jump_max
    - torque_rate_violations
    - levels.hands.min_distance
    - levels.hands.z_min
