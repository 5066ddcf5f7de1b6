name: integral_survey
description: >
  The survey's integral-Lyapunov example: m(x) x' = f(x) + u with
  m = exp(-x^2)(theta1 + theta2 x^2) and weighting alpha = exp(x^2)/(1 + x^2), so that
  m*alpha = (theta1 + theta2 x^2)/(1 + x^2); f = theta3 x^2. Tracks y_d = sin t with
  unknown theta1, theta2, theta3 (integral_adaptive, docs/theory.md §8).
states: [x]
inputs: [u]
parameters:
  theta1: {unknown: true, nominal: 0.5, sign: positive}
  theta2: {unknown: true, nominal: 0.5, sign: positive}
  theta3: {unknown: true, nominal: 0.0}
dynamics:
  x: (theta3*x**2 + u)*exp(x**2)/(theta1 + theta2*x**2)
output: x
design:
  method: integral_adaptive
  inertia: exp(-x**2)*(theta1 + theta2*x**2)
  force: theta3*x**2
  weighting: exp(x**2)/(1 + x**2)
  gains:
    k: 20
    gamma: 10
simulation:
  parameters: {theta1: 1.0, theta2: 2.0, theta3: -0.5}
  x0: [0.5]
  t_final: 20
  reference: sin(t)
