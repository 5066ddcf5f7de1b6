name: redesign_adaptive
description: >
  Adaptive Lyapunov redesign (eq. 49-55): x1' = x2, x2' = u + theta1*x1**2 + theta2*sin(x2)
  with the matched uncertainty omega(x)^T theta, omega = (x1**2, sin(x2)); nominal law and
  V0 = x^T P x from LQR on the linearisation.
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
  x2: u + theta1*x1**2 + theta2*sin(x2)
design:
  method: lyapunov_redesign
  uncertainty: adaptive
  Q: [1, 1]
  R: 1
  gains:
    gamma: [2, 2]
simulation:
  parameters: {theta1: 0.8, theta2: -0.5}
  x0: [1.0, 0.0]
  t_final: 20
