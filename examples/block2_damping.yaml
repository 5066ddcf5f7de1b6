name: block2_damping
description: >
  Nonlinear damping in vector form for block strict feedback (docs/theory.md §11, §13): the
  plant of block2 with a bounded disturbance on every state equation. Each block's v_i gets
  -kappa_i*Psi_i*Psi_i'*z_i, Psi_i = dz_i/dx the disturbance's regressor in the z_i equation,
  and with the weight kappa_2 = 2 (V = kappa_2*|z_1|^2/2 + |z_2|^2/2, eq. 149)
  V' <= -c0*V + d, d = sum_i rho_i*|delta|^2/(4*kappa_i): V is ultimately below d/c0.
  Tracks x1 -> 0.5 sin t and x2 -> 0.2.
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
  damping: 0.5
  weights: [2]
simulation:
  x0: [0.3, -0.2, 0, 0]
  t_final: 10
  reference: {x1: 0.5*sin(t), x2: 0.2}
  disturbance: {x1: 0.2*sin(3*t), x2: 0.1, x4: 0.3*cos(t)}
