name: mrac_second_order
description: >
  MRAC of an LTI plant in controllable canonical form (eq. 17-29): x1' = x2,
  x2' = -a1*x1 - a2*x2 + g*u with a1, a2, g unknown and g > 0; reference model with
  poles -2, -3 (unit DC gain), Q = 20 I, Gamma = 10 I.
states: [x1, x2]
inputs: [u]
parameters:
  a1:
    unknown: true
    nominal: 0.0
  a2:
    unknown: true
    nominal: 0.0
  g:
    unknown: true
    sign: positive
    nominal: 1.0
dynamics:
  x1: x2
  x2: -a1*x1 - a2*x2 + g*u
design:
  method: mrac
  reference_model:
    poles: [-2, -3]
  Q: [20, 20]
  gains:
    gamma: 10.0
simulation:
  parameters: {a1: -1.0, a2: 0.5, g: 2.0}
  x0: [0.5, 0.0]
  t_final: 40
  reference: sin(0.5*t) + 0.5*sin(1.3*t)
