name: integral_chain2
description: >
  The chain form of eq. 140-141 with n = 2: x1' = x2, m(x) x2' = f(x) + u with
  m = theta1 + theta2 (x1^2 + x2^2) > 0 and f = theta3 x1 x2, all three unknown.
  Filtered error s = e' + Lambda e (e = x1 - y_d), integral Lyapunov function
  V_0 = int_0^s sigma m(x1, sigma + nu) d sigma with x2 = s + nu; tracks y_d = sin t
  (integral_adaptive, docs/theory.md §8).
states: [x1, x2]
inputs: [u]
parameters:
  theta1: {unknown: true, nominal: 0.5, sign: positive}
  theta2: {unknown: true, nominal: 0.5, sign: positive}
  theta3: {unknown: true, nominal: 0.0}
dynamics:
  x1: x2
  x2: (theta3*x1*x2 + u)/(theta1 + theta2*(x1**2 + x2**2))
output: x1
design:
  method: integral_adaptive
  inertia: theta1 + theta2*(x1**2 + x2**2)
  force: theta3*x1*x2
  gains:
    k: 10
    Lambda: 2
    gamma: 5
simulation:
  parameters: {theta1: 1.0, theta2: 0.5, theta3: -0.8}
  x0: [0.5, 0.0]
  t_final: 20
  reference: sin(t)
