name: adaptive2
description: >
  Second-order parametric strict-feedback plant with two unknown parameters,
  overparameterised adaptive backstepping (one estimate per step), regulation,
  matrix adaptation gain (docs/theory.md §3).
states: [x1, x2]
inputs: [u]
parameters:
  a:
    unknown: true
    nominal: 0.0
  b:
    unknown: true
    nominal: 0.0
dynamics:
  x1: x2 + a*x1**2
  x2: u + a*sin(x1) + b*x1*x2
design:
  method: adaptive_backstepping
  gains:
    c: [1.5, 1.5]
    gamma: [[2, 0.5], [0.5, 1]]
simulation:
  parameters: {a: 1.0, b: -0.5}
  x0: [1.0, 0.0]
  t_final: 15
