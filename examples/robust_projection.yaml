name: robust_projection
description: >
  The drift example with smooth projection onto the bounds [-2, 3] of theta: a boundary
  layer of width (3 - (-2))/10 outside the box removes the outward part of the update, so
  theta_hat never leaves [-2.5, 3.5]; V' <= -(c1/2)*x1^2 + delta^2/(2*c1) given theta in
  its bounds (docs/theory.md §10).
states: [x1]
inputs: [u]
parameters:
  theta: {unknown: true, nominal: 0.0, bounds: [-2, 3]}
dynamics:
  x1: theta*x1 + u
design:
  method: tuning_functions
  gains: {c: 1, gamma: 2}
  adaptation: {modification: projection}
simulation:
  parameters: {theta: 1.0}
  x0: [1.0]
  t_final: 100
  disturbance: 0.5
