name: triangular3
description: >
  Three parametric strict-feedback chains with triangular inputs (eq. 143) and two unknown
  parameters shared by the chains: tuning functions with one estimate, the tuning function
  running over all chains. Tracks x1 -> sin t and x3 -> 0.5; the third chain is regulated.
states: [x1, x2, x3, x4, x5, x6]
inputs: [u1, u2, u3]
parameters:
  a: {unknown: true, nominal: 0.0}
  b: {unknown: true, nominal: 0.2}
dynamics:
  x1: x2 + a*x1**2
  x2: u1 + b*x1*x2
  x3: x4 + a*sin(x3)
  x4: (2 + cos(x3))*u2 + x1*u1 + b*x4**2
  x5: x6
  x6: u3 + a*x5*x1 + u1*u2 + b*u2
output: [x1, x3]
design:
  method: tuning_functions
  gains:
    c: 2
    gamma: 1
simulation:
  parameters: {a: 0.5, b: -0.3}
  x0: [0.2, 0, 0.1, 0, 0.3, 0]
  t_final: 15
  reference: {x1: sin(t), x3: 0.5}
