name: backstepping3
description: >
  Third-order strict-feedback plant with state-dependent virtual-control and input
  gains, known parameters, tracking y_r = 0.5 sin t (docs/theory.md §1).
states: [x1, x2, x3]
inputs: [u]
parameters:
  k: 0.5
dynamics:
  x1: k*sin(x1) + (2 + cos(x1))*x2
  x2: x1*x2 + x3
  x3: k*x2**2 + (1 + x1**2)*u
output: x1
design:
  method: backstepping
  gains:
    c: [2, 2, 2]
simulation:
  x0: [0.2, 0, 0]
  t_final: 15
  reference: 0.5*sin(t)
