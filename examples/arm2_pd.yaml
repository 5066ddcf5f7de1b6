name: arm2_pd
description: >
  Two-link arm in a vertical plane given by its inertia matrix, all parameters
  known: PD control plus gravity compensation to the constant set point of
  simulation.reference (REFERENCE q1_d, q2_d).
coordinates: [q1, q2]
inputs: [tau1, tau2]
parameters:
  a: 2.6
  b: 0.8
  c: 0.64
  g1: 21.6
  g2: 7.85
inertia_matrix:
  - [a + 2*b*cos(q2), c + b*cos(q2)]
  - [c + b*cos(q2), c]
potential_energy: g1*sin(q1) + g2*sin(q1 + q2)
design:
  method: robot_pd
  gains:
    Kp: [60, 40]
    Kd: [15, 10]
simulation:
  x0: [0, 0, 0, 0]
  t_final: 10
  reference: {q1: 1.0, q2: -0.5}
