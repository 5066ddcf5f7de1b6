name: mrac_nonlinear
description: >
  MRAC for the nonlinear canonical form (eq. 30-38): x1' = x2,
  x2' = theta1*x1**3 + theta2*x2*Abs(x2) + u with theta unknown; reference model
  s**2 + 3 s + 2 (coefficients a_m1 = 2, a_m2 = 3), gain 2.
states: [x1, x2]
inputs: [u]
parameters:
  theta1:
    unknown: true
    nominal: 0.0
  theta2:
    unknown: true
    nominal: 0.0
dynamics:
  x1: x2
  x2: theta1*x1**3 + theta2*x2*Abs(x2) + u
design:
  method: mrac
  reference_model:
    coefficients: [2, 3]
    gain: 2
  gains:
    gamma: [4, 4]
simulation:
  parameters: {theta1: -0.5, theta2: 0.3}
  x0: [0.2, 0.0]
  t_final: 30
  reference: sign(sin(0.4*t))
