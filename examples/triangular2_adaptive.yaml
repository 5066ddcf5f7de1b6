name: triangular2_adaptive
description: >
  Two chains, each with its own unknown parameter, coupled through the second chain's first
  equation (x3' uses x2 of the first chain) and through u1 in its last one. Overparameterised
  adaptive backstepping: every step estimates the parameters its regressor involves. Tracks
  x1 -> 0.5 sin t and regulates the second chain.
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
  method: adaptive_backstepping
  gains:
    c: 3
    gamma: 10
simulation:
  parameters: {a: 0.8, b: -0.5}
  x0: [0.3, 0, 0.2, 0]
  t_final: 15
  reference: 0.5*sin(t)
