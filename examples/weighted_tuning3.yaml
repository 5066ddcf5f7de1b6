name: weighted_tuning3
description: >
  Weighted Lyapunov function (eq. 149) with tuning functions: x1' = x2 + theta*x1^2,
  x2' = x3, x3' = u, theta unknown, tracking y_r = 0.5 sin t. With
  V = sum rho_i z_i^2/2 + theta_tilde^2/(2 gamma), rho_i = prod_{j>i} kappa_j, each alpha_i
  cancels kappa_i*z_(i-1), the tuning functions are tau_i = tau_(i-1) + rho_i*w_i*z_i and
  V' = -sum rho_i c_i z_i^2 (docs/theory.md §12).
states: [x1, x2, x3]
inputs: [u]
parameters:
  theta: {unknown: true, nominal: 0.0}
dynamics:
  x1: x2 + theta*x1**2
  x2: x3
  x3: u
output: x1
design:
  method: tuning_functions
  gains: {c: [1, 1, 1], gamma: 2}
  weights: [4, 2]
simulation:
  parameters: {theta: 0.8}
  x0: [0.3, 0, 0]
  t_final: 20
  reference: 0.5*sin(t)
