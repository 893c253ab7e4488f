suite: 1
description: >
  The shipped regression suite of `nscli check`: every shipped scenario under every
  method, compared with results/baselines/, and the claims of Dietrich et al. 2012/2013
  that the simulation reproduces (docs/findings.md) as expectations.
baselines: ../results/baselines      # relative to this file; one <run>/<method>.json each

# Tolerances: defaults by metric (README, "Guarding your controller in CI"); override
# here for the whole suite, per run or per method, by metric key or glob, e.g.
#   tolerances:
#     levels.*.settling_time: {abs: 0.005}          # [s]
#     timing.step_time_us_median: {rel: 0.5}        # timing is ignored unless given one
#     levels.wall.z_max: ignore

runs:
  # 2012 Fig. 2-3: wall potential above a joint impedance (N'_max = 5)
  - scenario: slider_wall.yaml
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}      # shaped activation: no step above 1000 Nm/s
          torque_jump_max: {lt: 1.0}           # [Nm] (0.70)
          levels.wall.activation_switches: {eq: 0}
      discontinuous:
        expect:
          torque_jump_max: {gt: 10.0}          # [Nm] the classical projector jumps (25.2)
          levels.wall.activation_switches: {gt: 10}   # and chatters at the border (19)
      dls: {}
      hqp:                                     # peers (README "QP controllers"): no claims but
        expect:                                # what their formulation guarantees and holds
          torque_rate_violations: {eq: 0}      # the barrier binds once and stays (0.32 Nm)
      weighted: {}
      tsid: &tsid                              # TSID itself: needs its environment (`nscli tsid setup`),
        tolerances:                            # else skipped; the environment's versions are not
          method.environment.*: ignore         # metrics (setup pins tsid and pin, not numpy or python)

  # 2012 Sec. IV-A, Fig. 4-7: singularity avoidance above a Cartesian impedance (W = M)
  - scenario: planar3_singularity.yaml
    expect:
      levels.singularity.z_min: {gt: 0.10}     # every method keeps z above `full`
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}      # Fig. 7: no torque discontinuity
          torque_jump_max: {lt: 1.0}           # [Nm] (0.253)
          levels.singularity.activation_switches: {eq: 0}
      discontinuous:
        expect:
          torque_jump_max: {gt: 2.5}           # [Nm] >= 10x the continuous one (3.61)
          torque_rate_violations: {gt: 0}
          levels.singularity.activation_switches: {gt: 10}
          levels.singularity.time_fully_active: {gt: 1.0}      # [s]
          levels.singularity.priority_leak_max_full: {lt: 1.0e-9}   # strict while fully active
      dls: {}
      hqp: {}                                  # finding: the barrier chatters (44 active-set changes)
      weighted: {}

  # the same with the static projector (W = I): Fig. 6's test passes, yet it leaks
  - scenario: planar3_singularity.yaml
    name: planar3_singularity_identity
    set: {projector.weighting: identity}
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}
          torque_jump_max: {lt: 1.0}           # [Nm] (0.457)
      discontinuous:
        # chaotic (finding, docs/findings.md "Rounding and chaos"): the chattering run
        # amplifies a rounding difference of 1e-14 rad to 1e-3 rad within 2.8 s (numpy vs
        # compiled kernels), so what depends on the late trajectory is compared loosely;
        # the jumps, leaks and the claims below do not depend on it
        tolerances:
          "*feasibility_ratio_min": {rel: 0.8}
          torque_rate_violations: {rel: 0.05}
          levels.*.time_*: {abs: 0.01}                                  # [s]
          levels.*.z_min: {rel: 0.3}
          levels.*.priority_leak_force_max_full: {abs: 1.0e-12}         # round-off
          levels.tcp.*: {rel: 0.2}
        expect:
          levels.singularity.time_fully_active: {gt: 0.1}              # [s]
          levels.singularity.priority_leak_force_max_full: {lt: 1.0e-9}  # Fig. 6: J^{+T} N tau_2 = 0
          levels.singularity.priority_leak_max_full: {gt: 1.0}         # finding: J M^-1 N tau_2 != 0
          torque_rate_violations: {gt: 0}

  # 2013 Sec. VII-A, simulation 1 (Table I, II), tau_mu of eq. (22)
  - scenario: planar4_sim1.yaml
    methods:
      continuous: &sim1_strict
        expect:
          tau_mu_max: {gt: 10.0}                   # [Nm] tau_mu is not small (55)...
          tau_mu_power_max: {lt: 1.0e-6}           # [W] ...but power-conserving (1.9e-7: round-off)
          levels.tcp.settling_time: {lt: 0.5}  # "They all converge to zero within less than 0.5 s"
          levels.rotation.settling_time: {lt: 0.5}
          levels.joint1.settling_time: {lt: 0.5}
          levels.tcp.priority_leak_max: {lt: 1.0e-9}       # strict hierarchy (cf. Fig. 5)
          levels.rotation.priority_leak_max: {lt: 1.0e-9}
      discontinuous: *sim1_strict              # no constraint: the same classical hierarchy
      dls:                                     # damped: not strict, not claimed
        expect:
          tau_mu_max: {gt: 10.0}
          tau_mu_power_max: {lt: 1.0e-6}
      hqp:
        tolerances: &peer_tau_mu                   # tau_mu's power is round-off; at the speeds the
          tau_mu_power_max: {abs: 1.0e-4}          # peers reach it is 1e-6..2e-5 W and moves with
        expect:                                    # the arithmetic (numpy kernels: 1.8e-6 -> 3.4e-6)
          levels.tcp.priority_leak_max: {lt: 1.0e-9}       # strict by construction (5e-12)
          levels.rotation.priority_leak_max: {lt: 1.0e-9}
      weighted:
        tolerances: *peer_tau_mu
        expect:
          levels.tcp.priority_leak_max: {gt: 1.0}          # soft priorities leak (11 m/s^2)
      tsid: *tsid

  # 2013 Sec. VII-A, simulation 2 (low damping), energies of Fig. 7
  - scenario: planar4_sim2.yaml
    methods:
      continuous: &sim2_strict
        expect:
          tau_mu_max: {gt: 10.0}                   # [Nm] (120)
          tau_mu_power_max: {lt: 1.0e-6}           # [W] (3.6e-7)
          levels.tcp.energy_final: {lt: 1.0e-9}      # [J] S_1 goes to 0
          levels.tcp.settling_time: {lt: 1.0}        # [s] (0.513)
          levels.rotation.settling_time: {lt: 3.0}   # every level converges within the run
          levels.joint1.settling_time: {lt: 3.0}
          levels.tcp.priority_leak_max: {lt: 1.0e-9}
          levels.rotation.priority_leak_max: {lt: 1.0e-9}
      discontinuous: *sim2_strict
      dls:
        expect:
          tau_mu_max: {gt: 10.0}
          tau_mu_power_max: {lt: 1.0e-6}
      hqp:
        tolerances: *peer_tau_mu
        expect:
          levels.tcp.priority_leak_max: {lt: 1.0e-9}
          levels.rotation.priority_leak_max: {lt: 1.0e-9}
      weighted:
        tolerances: *peer_tau_mu
        expect:
          levels.tcp.priority_leak_max: {gt: 1.0}          # (8.7 m/s^2)
      tsid: *tsid

  # 2012 Sec. IV-B, Fig. 10-11 on a Panda: table avoidance above a 6-DOF impedance
  - scenario: panda_table.yaml
    expect:
      levels.table_avoidance.min_distance: {gt: 0.0}     # [m] no contact (0.039 / 0.045)
      levels.table_avoidance.penetration_max: {eq: 0.0}
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}                # within libfranka's 1000 Nm/s
          torque_jump_max: {lt: 1.0}                     # [Nm] (0.12)
          levels.table_avoidance.activation_switches: {le: 2}   # one contact episode, no chatter
      discontinuous:
        expect:
          torque_jump_max: {gt: 5.0}                     # [Nm] Fig. 11 right: peaks (24.3)
          torque_rate_violations: {gt: 0}
          levels.table_avoidance.activation_switches: {gt: 10}  # chattering at the border (29)
      dls: {}
      hqp:
        expect:
          torque_rate_violations: {eq: 0}                # the barrier binds once (0.11 Nm)
          levels.table_avoidance.z_min: {gt: 0.0199}     # [m] held at `full` = 0.02
      weighted:
        expect:
          levels.table_avoidance.z_min: {gt: 0.0199}     # [m] hard barrier (0.0212)

  # 2012 Fig. 8-9 on Baxter: hand-to-hand self-collision avoidance
  - scenario: baxter_hands.yaml
    expect:
      levels.hands.min_distance: {gt: 0.0}               # [m] (0.074 / 0.092)
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}
          levels.hands.activation_switches: {le: 2}
      discontinuous:
        expect:
          torque_rate_violations: {gt: 0}
          levels.hands.activation_switches: {gt: 10}      # (40)
      dls: {}
      hqp: {}
      weighted: {}

  # a capsule parallel to a wall face (issue 14): smooth witnesses near parallel
  - scenario: panda_wall.yaml
    expect:
      levels.wall_avoidance.min_distance: {gt: 0.0}      # [m] no contact
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}                # within libfranka's 1000 Nm/s
          torque_jump_max: {lt: 1.0}                     # [Nm] (0.66)
      discontinuous:
        expect:
          torque_jump_max: {gt: 5.0}                     # [Nm] the classical projector jumps
          torque_rate_violations: {gt: 0}
      dls: {}
      hqp: {}
      weighted: {}
  # the same with exact witnesses (witness_band: 0): link7's closest point flips from one
  # end of its capsule to the other and the continuous method jumps (3.07 Nm, 2 violations)
  - scenario: panda_wall.yaml
    name: panda_wall_exact
    set: {tasks.wall_avoidance.witness_band: 0}
    methods:
      continuous:
        expect:
          torque_jump_max: {gt: 1.0}                     # [Nm] the defect the band removes
  # the Panda with its mesh collision geometry (robots/panda_meshes.yaml): link7 and the hand
  # as capsules fitted to their meshes, then as the meshes' convex hulls (`geometry: convex`),
  # whose flat faces turn parallel to the wall: the witness jumps across a face (docs/findings.md)
  - scenario: panda_wall.yaml
    name: panda_wall_fitted
    set: {robot.name: panda_meshes}
    expect:
      levels.wall_avoidance.min_distance: {gt: 0.0}      # [m] no contact
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}
          torque_jump_max: {lt: 1.0}                     # [Nm] (0.66)
      discontinuous: {}
      dls: {}
      hqp: {}
      weighted: {}
  - scenario: panda_wall.yaml
    name: panda_wall_convex
    set: {robot.name: panda_meshes, tasks.wall_avoidance.geometry: convex}
    expect:
      levels.wall_avoidance.min_distance: {gt: 0.0}      # [m] no contact
    methods:
      continuous:
        expect:
          torque_jump_max: {gt: 1.0}                     # [Nm] finding: a hull face parallel to the wall (6.9)
      discontinuous: {}
      dls: {}
      hqp: {}
      weighted: {}

  # the table physical (issue 14 item 6): the plant collides with it. Guarded by the
  # avoidance, no method touches it (the plant measures no contact)
  - scenario: panda_table_physical.yaml
    expect:
      contact_steps: {eq: 0}                             # the plant measured no contact
      contact_force_max: {eq: 0.0}                       # [N]
      levels.table_avoidance.min_distance: {gt: 0.02}    # [m] (0.021 hqp .. 0.044 dls)
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}
          torque_jump_max: {lt: 1.0}                     # [Nm] (0.19)
      discontinuous:
        expect:
          torque_jump_max: {gt: 5.0}                     # [Nm] (47)
      dls: {}
      hqp: {}
      weighted: {}
  # the avoidance on the wrist only: the fingers press on the table (the TCP is commanded
  # 35 mm into it) while the constraint's own distance stays positive; at rest the table
  # holds the TCP impedance's force, K_z (z - z_d) = 50.1 N (statics; tests/test_physical.py)
  - scenario: panda_table_physical.yaml
    name: panda_table_physical_wrist_only
    set: {tasks.table_avoidance.links: [panda_link7]}
    methods:
      continuous:
        expect:
          contact_steps: {gt: 2000}                      # from t = 2.64 s on (2358)
          contact_impulse: {gt: 100.0}                   # [N s] ~50 N for 2.36 s (110.8)
          contact_force_max: {gt: 500.0}                 # [N] the impact step (1199)
          contact_penetration_max: {lt: 1.0e-4}          # [m] the contact solver's (1.7e-5)
          levels.table_avoidance.penetration_max: {eq: 0.0}   # what the controller saw of it
          levels.table_avoidance.min_distance: {gt: 0.05}     # [m] the wrist stays away (0.075)

  # the same descent in 0.3 s instead of 3 s (peak TCP speed ~2 m/s): the repulsive potential
  # of the projector methods (2000 N/m over the 30 mm band) does not absorb the arm's kinetic
  # energy, the hand hits the table once (one step's impulse, several kN) and bounces off; the
  # QP peers' barrier (z'' bounded, damped critically, full torque authority) stops it in time
  - scenario: panda_table_physical.yaml
    name: panda_table_physical_fast
    set: {tasks.tcp.trajectory.waypoints.1.t: 0.8, sim.duration: 1.8}
    methods:
      continuous:
        expect:
          contact_impulse: {gt: 1.0}                     # [N s] (7.07)
      discontinuous:
        expect:
          contact_impulse: {gt: 1.0}                     # [N s] (7.21)
      dls:
        expect:
          contact_impulse: {gt: 1.0}                     # [N s] (5.17)
      hqp:
        expect:
          contact_steps: {eq: 0}
      weighted:
        expect:
          contact_steps: {eq: 0}

  # a bare URDF (mesh collision geometry, continuous joints) drawing a circle past a ball
  - scenario: arm4c_circle.yaml
    expect:
      levels.ball_avoidance.min_distance: {gt: 0.0}      # [m] no contact
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}
          torque_jump_max: {lt: 1.0}                     # [Nm] (0.053)
      discontinuous:
        expect:
          torque_jump_max: {gt: 5.0}                     # [Nm] (104)
      dls: {}
      hqp: &arm4c_unstable
        # finding (docs/findings.md): the posture level, decoupled exactly in the one direction
        # the TCP leaves it, runs unstable at 1 kHz; the oscillation's details depend on rounding
        # (numpy kernels: feasibility_ratio_min 0.077 -> 0.022), its existence does not
        tolerances:
          "*": {rel: 1.0, abs: 1.0}
        expect:
          torque_rate_violations: {gt: 1000}             # (4796)
          torque_jump_max: {gt: 50.0}                    # [Nm] (187)
      weighted: *arm4c_unstable                          # (4480, 200 Nm)
  # the same with exact bodies (`geometry: convex`): link3 and link4 as the convex hulls of
  # their URDF meshes (coal) instead of the fitted capsules (docs/findings.md)
  - scenario: arm4c_circle.yaml
    name: arm4c_circle_convex
    set: {tasks.ball_avoidance.geometry: convex}
    expect:
      levels.ball_avoidance.min_distance: {gt: 0.0}      # [m] no contact
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}
          torque_jump_max: {lt: 1.0}                     # [Nm] point-to-hull distance is C^1
      discontinuous: {}
      dls: {}
      hqp: *arm4c_unstable
      weighted: *arm4c_unstable

  # a joint end stop (z = joint angle) against a TCP task pulling past it
  - scenario: panda_joint_limit.yaml
    expect:
      levels.joint1_stop.z_max: {lt: 0.5}                # [rad] the stop holds (0.42)
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}
          levels.joint1_stop.activation_switches: {eq: 0}
      discontinuous:
        expect:
          levels.joint1_stop.activation_switches: {gt: 10}   # (25)
      dls: {}
      hqp:
        expect:
          torque_rate_violations: {eq: 0}                # the barrier binds once (0.025 Nm)
      weighted: {}
      tsid: *tsid

  # UR5 driven to the stretched-elbow singularity
  - scenario: ur5_singularity.yaml
    methods:
      continuous:
        expect:
          torque_rate_violations: {eq: 0}
          torque_jump_max: {lt: 1.0}                     # [Nm] (0.089)
      discontinuous:
        expect:
          torque_jump_max: {gt: 50.0}                    # [Nm] sigma crosses epsilon (221)
      dls: {}
      hqp: {}                                            # rides its torque bounds (finding)
      weighted: {}
      tsid: *tsid

  # dynamic hierarchies: a task enters and leaves; two levels swap and swap back
  - scenario: panda_task_switch.yaml
    methods:
      continuous:
        expect:
          events[0].torque_rate_violations: {eq: 0}
          events[1].torque_rate_violations: {eq: 0}
          events[0].priority_leak_max_after: {lt: 1.0e-9}  # strict outside the windows
          events[1].priority_leak_max_after: {lt: 1.0e-9}
      discontinuous:
        expect:
          events[0].torque_jump_max: {gt: 5.0}            # [Nm] (16.9)
          events[1].torque_jump_max: {gt: 5.0}            # [Nm] (10.6)
      hqp:                                                # a classical QP stack switches too
        expect:
          events[0].torque_jump_max: {gt: 5.0}            # [Nm] (91)
          events[0].priority_leak_max_after: {lt: 1.0e-9}
      weighted: {}
  - scenario: planar4_priority_swap.yaml
    methods:
      continuous:
        expect:
          events[0].torque_rate_violations: {eq: 0}
          events[1].torque_rate_violations: {eq: 0}
          events[0].priority_leak_max_after: {lt: 1.0e-9}
          events[1].priority_leak_max_after: {lt: 1.0e-9}
      discontinuous:
        expect:
          events[0].torque_jump_max: {gt: 100.0}          # [Nm] (458)
          events[1].torque_jump_max: {gt: 100.0}          # [Nm] (441)
      hqp: {}
      weighted: {}
