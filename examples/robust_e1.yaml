name: robust_e1
description: >
  The drift example with the e1-modification: the leakage nu*|x1|*(theta_hat - theta0)
  vanishes with the error. V' <= -|x1|*(c1*|x1| + (nu/2)*(|theta_err|^2 - (theta - theta0)^2)
  - |delta|), so V' <= 0 whenever V exceeds the stated level (docs/theory.md §10).
states: [x1]
inputs: [u]
parameters:
  theta: {unknown: true, nominal: 0.0}
dynamics:
  x1: theta*x1 + u
design:
  method: tuning_functions
  gains: {c: 1, gamma: 2}
  adaptation: {modification: e1, nu: 0.2}
simulation:
  parameters: {theta: 1.0}
  x0: [1.0]
  t_final: 100
  disturbance: 0.5
