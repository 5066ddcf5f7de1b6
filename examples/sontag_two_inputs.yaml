name: sontag_two_inputs
description: >
  Two inputs, control-affine x1' = x1*x2 + u1, x2' = sin(x1) + (1 + x1**2)*u2 with the
  CLF V = (x1**2 + x2**2)/2: Sontag's formula with the row b = L_gV = (x1, (1 + x1**2)*x2),
  u = -kappa(a, |b|^2) b^T and V' = -sqrt(a^2 + |b|^4).
states: [x1, x2]
inputs: [u1, u2]
dynamics:
  x1: x1*x2 + u1
  x2: sin(x1) + (1 + x1**2)*u2
design:
  method: sontag
  clf: (x1**2 + x2**2)/2
simulation:
  x0: [1.0, -1.5]
  t_final: 10
