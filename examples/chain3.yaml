name: chain3
description: >
  Third-order parametric strict-feedback chain x_i' = x_{i+1} + θ x_i² tracking
  y_r = sin t with a single estimate of θ (tuning functions).
states: [x1, x2, x3]
inputs: [u]
parameters:
  theta:
    unknown: true
    nominal: 0.0
dynamics:
  x1: x2 + theta*x1**2
  x2: x3 + theta*x2**2
  x3: u + theta*x3**2
output: x1
design:
  method: tuning_functions
  gains:
    c: [2, 2, 2]
    gamma: 1.0
simulation:
  parameters: {theta: 0.7}
  x0: [0.5, 0, 0]
  t_final: 20
  reference: sin(t)
