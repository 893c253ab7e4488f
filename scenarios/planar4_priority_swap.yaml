schema: 1
name: planar4_priority_swap
description: >
  The 2013 4-DOF example (Table I/II, simulation 1 gains) with levels 2 and 3 swapped
  midway and back: a dynamic variation of the priority order (2012, abstract). Level 3
  holds joints 1 and 3 (the paper: joint 1 only) so that levels 2 and 3 conflict in
  steady state (2 + 1 + 2 > 4 DOF) and the order decides which of them gives way.
robot:
  name: planar4
  q0: [0.400, -0.509, -1.658, 0.397]
sim:
  dt: 0.001
  duration: 3.0
tasks:
  - name: tcp
    kind: cartesian_position
    frame: tcp
    axes: [x, z]
    stiffness: [1000, 1000]
    damping: [40, 40]
    target: [0.90, 0.80]
  - name: rotation
    kind: cartesian_orientation
    frame: tcp
    axes: [ry]
    stiffness: 800
    damping: 5
    target: [0.0, 1.57, 0.0]
  - name: joints13
    kind: joint
    joints: [j1, j3]
    stiffness: [2400, 2400]
    damping: [15, 15]
    target: [0.35, -1.40]
schedule:
  - {at: 1.0, over: 0.3, swap: [rotation, joints13]}     # the joint task becomes level 2
  - {at: 2.0, over: 0.3, swap: [joints13, rotation]}     # and back
projector:
  method: continuous
  weighting: dynamic
