suite: 1
description: >
  The example plugin's own regression suite: its scenario under its methods and a shipped
  one, against the baselines stored beside this file. Run: nscli check suite.yaml
baselines: baselines                 # relative to this file

runs:
  - scenario: scenarios/planar4_floor.yaml
    expect:
      levels.floor.z_min: {gt: 0.0}               # [m] the TCP never passes the floor
    methods:
      continuous:
        expect:
          torque_jump_max: {lt: 10.0}             # [Nm] shaped activations: no switching jump
      threshold:
        expect:
          torque_jump_max: {gt: 10.0}             # [Nm] a binary entry of the constraint jumps
          levels.floor.priority_leak_max_full: {lt: 1.0e-9}   # strict while fully active (binary projector)
      weighted:
        expect:
          levels.tcp.priority_leak_max: {gt: 1.0e-3}          # soft priorities are not strict
