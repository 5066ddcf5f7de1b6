name: triangular2_weights
description: >
  Weighted Lyapunov function (eq. 149) on two triangular chains (eq. 143) with tuning functions
  and the sigma-modification: one list of weights per input's chain, [kappa_2] for the chain
  x1 -> x2 <- u1 and [kappa_4] for x3 -> x4 <- u2. V = sum rho_k z_k^2/2 + theta_tilde' Gamma^-1
  theta_tilde/2 with rho = (4, 1, 2, 1), each alpha cancels kappa*z of its chain's previous
  step, the tuning function runs over both chains as tau_k = tau_(k-1) + rho_k*w_k*z_k, and
  V' <= -c0*V + d (docs/theory.md §12, §13). Tracks x1 -> 0.5 sin t.
states: [x1, x2, x3, x4]
inputs: [u1, u2]
parameters:
  a: {unknown: true, nominal: 0.0}
  b: {unknown: true, nominal: 0.0}
dynamics:
  x1: x2 + a*x1**2
  x2: u1
  x3: x4 + 0.5*x2 + b*x3
  x4: (1 + x3**2)*u2 + u1
output: x1
design:
  method: tuning_functions
  gains:
    c: 3
    gamma: 10
  adaptation: {modification: sigma, sigma: 0.05}
  weights: [[4], [2]]
simulation:
  parameters: {a: 0.8, b: -0.5}
  x0: [0.3, 0, 0.2, 0]
  t_final: 15
  reference: 0.5*sin(t)
