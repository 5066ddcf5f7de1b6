name: robust_sigma
description: >
  The drift example: x1' = theta*x1 + u with a constant disturbance 0.5 on x1'. The pure
  gradient law lets theta_hat grow without bound; the sigma-modification
  theta_hat' = gamma*(tau - sigma*(theta_hat - theta0)) gives V' <= -c0*V + d, an ultimate
  bound V <= d/c0 with c0 = min(c1, gamma*sigma) and d = sigma*(theta - theta0)^2/2
  + delta^2/(2*c1) (docs/theory.md §10).
states: [x1]
inputs: [u]
parameters:
  theta: {unknown: true, nominal: 0.0}
dynamics:
  x1: theta*x1 + u
design:
  method: tuning_functions
  gains: {c: 1, gamma: 2}
  adaptation: {modification: sigma, sigma: 0.1}
simulation:
  parameters: {theta: 1.0}
  x0: [1.0]
  t_final: 100
  disturbance: 0.5
