name: structured_eq150
description: >
  The survey's eq. 150-158 in the corrected form (docs/theory.md §12):
  x1' = theta*x2 - theta*x1, x2' = -x1*u with theta > 0 unknown and an input gain -x1 that
  vanishes at the origin. alpha1 = c*x1, z2 = x2 - c*x1, V = weight2*x1^2/2 + z2^2/2 +
  (theta - theta_hat)^2/(2*gamma) (weighted, eq. 149), u = (weight2 + c - c^2)*theta_hat,
  theta_hat' = gamma*(weight2 + c - c^2)*z2*x1, V' = -weight2*(1 - c)*theta*x1^2 - c*theta*z2^2.
  Nothing divides by x1.
states: [x1, x2]
inputs: [u]
parameters:
  theta: {unknown: true, nominal: 0.5, sign: positive}
dynamics:
  x1: theta*x2 - theta*x1
  x2: -x1*u
design:
  method: structured_adaptive
  gains: {c: 0.5, gamma: 2}
  weights: [2]
simulation:
  parameters: {theta: 1.5}
  x0: [1.0, -0.5]
  t_final: 40
