schema: 1
name: panda_task_switch
description: >
  A dynamic hierarchy on a Panda (Dietrich et al. 2012, abstract: dynamic variations of
  the hierarchy): while the TCP moves along a line (level 1), an orientation task that
  tilts the hand by 0.3 rad enters the hierarchy at 1.0 s and leaves it at 3.5 s
  (level 2); posture is the lowest level. Users of other stacks report jumps exactly
  here (TSID #88, CartesianInterface #65, OpenSoT #72).
robot:
  name: panda
sim:
  dt: 0.001
  duration: 5.0
tasks:
  - name: tcp
    kind: cartesian_position
    frame: tcp
    stiffness: 1000
    damping: 60
    trajectory:
      kind: min_jerk
      waypoints:
        - {t: 0.5, value: [0.30687, 0.0, 0.48688]}
        - {t: 4.5, value: [0.30687, 0.25, 0.48688]}
  - name: orientation
    kind: cartesian_orientation
    frame: tcp
    stiffness: 40
    damping: 2
    target: [3.14159, 0.3, 0.0]          # hand pointing down, tilted 0.3 rad about y
  - name: posture
    kind: joint
    stiffness: 10
    damping: 2
    target: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
schedule:
  - {at: 1.0, over: 0.5, activate: orientation}
  - {at: 3.5, over: 0.5, deactivate: orientation}
projector:
  method: continuous
  weighting: dynamic
