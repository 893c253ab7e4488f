sweep: 1
name: slider_nmax
description: >
  Dietrich et al. 2012, Fig. 3: the 1-DOF slider of slider_wall.yaml across the steepest
  slope N'_max of the shaped activation, the paper's 2, 5 and 20 plus every integer from
  1 to 30, under the continuous and the discontinuous projector. Wall stiffness 200 N/m
  is the shipped scenario (the numbers of docs/findings.md); stiffness 0 makes the wall a
  pure projection lock, so that the pull drives the mass through the whole transition
  band and the closed loop traces N_des(z) and its slope (figure fig3: max |dN/dz| is the
  configured N'_max).
scenarios: [../slider_wall.yaml]
methods: [continuous, discontinuous]
grid:
  tasks.wall.activation.n_max: [2, 5, 20, "1:30:30"]
  tasks.wall.stiffness: [200, 0]
figures:
  metrics:
    - torque_jump_max
    - projected_torque_rate_max
    - torque_rate_violations
    - levels.wall.activation_switches
    - levels.wall.z_max
    - levels.pull.error_final
  curves:
    - name: fig3
      title: "2012 Fig. 3 in closed loop: N_des(z) and dN_des/dz of the wall (continuous, wall stiffness 0)"
      x: z.wall
      y: [n_des.wall]
      slope: true
      where: {method: continuous, tasks.wall.stiffness: 0, tasks.wall.activation.n_max: [2, 5, 20]}
      label: tasks.wall.activation.n_max
