name: block2
description: >
  Block strict feedback with two inputs: x1, x2 are driven by (x3, x4) through the
  state-dependent 2x2 matrix G_1 = [[2 + cos x1, sin(x2)/2], [sin(x1)/2, 2 + cos x2]], and
  (x3, x4) by (u1, u2) through G_2 = [[3 + sin x4, 1], [-1, 2 + cos x3]]; both are invertible
  everywhere. Vector backstepping tracks x1 -> 0.5 sin t and x2 -> 0.2.
states: [x1, x2, x3, x4]
inputs: [u1, u2]
dynamics:
  x1: x1**2 + (2 + cos(x1))*x3 + 0.5*sin(x2)*x4
  x2: sin(x1) + 0.5*sin(x1)*x3 + (2 + cos(x2))*x4
  x3: x1*x4 + (3 + sin(x4))*u1 + u2
  x4: x3**2 - u1 + (2 + cos(x3))*u2
output: [x1, x2]
design:
  method: backstepping
  gains:
    c: 2
simulation:
  x0: [0.3, -0.2, 0, 0]
  t_final: 10
  reference: {x1: 0.5*sin(t), x2: 0.2}
