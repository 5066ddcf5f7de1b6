name: lqr_double_integrator
description: >
  Double integrator x1' = x2, x2' = u with LQR weights Q = I, R = 1.
  Known answer: K = [1, sqrt(3)], P = [[sqrt(3), 1], [1, sqrt(3)]].
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x2
  x2: u
design:
  method: lqr
  Q: [1, 1]
  R: 1
simulation:
  x0: [1.0, -0.5]
  t_final: 10
