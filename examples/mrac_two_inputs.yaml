name: mrac_two_inputs
description: >
  Multi-input MRAC: two coupled first-order axes x' = A x + B Lambda u with unknown drift
  coefficients and unknown input gains of known sign (Lambda = diag(l1, l2)), following the
  reference model x_m' = A_m x_m + B_m r with A_m = [[-2, 0], [0, -3]], B_m = diag(2, 3)
  and constant commands r = (1, -0.5).
  Matching: K* = Lambda^-1 (A_m - A), K_r* = Lambda^-1 B_m.
states: [x1, x2]
inputs: [u1, u2]
parameters:
  a1: {unknown: true, nominal: 0.0}
  a2: {unknown: true, nominal: 0.0}
  l1: {unknown: true, nominal: 1.0, sign: positive}
  l2: {unknown: true, nominal: -1.0, sign: negative}
dynamics:
  x1: a1*x1 + 0.5*x2 + l1*u1
  x2: x1 - a2*x2 + l2*u2
output: [x1, x2]
design:
  method: mrac
  reference_model:
    A: [[-2, 0], [0, -3]]
    B: [[2, 0], [0, 3]]
  Q: 10
  gains:
    gamma: 10
simulation:
  parameters: {a1: 1.0, a2: -0.5, l1: 2.0, l2: -1.5}
  x0: [1.0, -1.0]
  t_final: 40
  reference: {x1: 1, x2: -0.5}
