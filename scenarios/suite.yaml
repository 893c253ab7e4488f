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
        expect:
          levels.singularity.time_fully_active: {gt: 0.1}              # [s]
          levels.singularity.priority_leak_force_max_full: {lt: 1.0e-9}  # Fig. 6: J^{+T} N tau_2 = 0
          levels.singularity.priority_leak_max_full: {gt: 1.0}         # finding: J M^-1 N tau_2 != 0
          torque_rate_violations: {gt: 0}

  # 2013 Sec. VII-A, simulation 1 (Table I, II), tau_mu of eq. (22)
  - scenario: planar4_sim1.yaml
    expect:
      tau_mu_max: {gt: 10.0}                   # [Nm] tau_mu is not small (55)...
      tau_mu_power_max: {lt: 1.0e-6}           # [W] ...but power-conserving (1.3e-7: round-off)
    methods:
      continuous: &sim1_strict
        expect:
          levels.tcp.settling_time: {lt: 0.5}  # "They all converge to zero within less than 0.5 s"
          levels.rotation.settling_time: {lt: 0.5}
          levels.joint1.settling_time: {lt: 0.5}
          levels.tcp.priority_leak_max: {lt: 1.0e-9}       # strict hierarchy (cf. Fig. 5)
          levels.rotation.priority_leak_max: {lt: 1.0e-9}
      discontinuous: *sim1_strict              # no constraint: the same classical hierarchy
      dls: {}                                  # damped: not strict, not claimed

  # 2013 Sec. VII-A, simulation 2 (low damping), energies of Fig. 7
  - scenario: planar4_sim2.yaml
    expect:
      tau_mu_max: {gt: 10.0}                   # [Nm] (120)
      tau_mu_power_max: {lt: 1.0e-6}           # [W] (2.3e-7)
    methods:
      continuous: &sim2_strict
        expect:
          levels.tcp.energy_final: {lt: 1.0e-9}      # [J] S_1 goes to 0
          levels.tcp.settling_time: {lt: 1.0}        # [s] (0.513)
          levels.rotation.settling_time: {lt: 3.0}   # every level converges within the run
          levels.joint1.settling_time: {lt: 3.0}
          levels.tcp.priority_leak_max: {lt: 1.0e-9}
          levels.rotation.priority_leak_max: {lt: 1.0e-9}
      discontinuous: *sim2_strict
      dls: {}
