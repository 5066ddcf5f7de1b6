name: redesign_sign
description: >
  Robust Lyapunov redesign, sign mode (eq. 56): pendulum x1' = x2, x2' = -sin(x1) + u + delta
  with |delta| <= 0.4; nominal u0 = sin(x1) - x1 - x2 with V0 = 1.5 x1^2 + x1 x2 + x2^2
  (V0' = -x1^2 - x2^2 along the nominal loop).
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x2
  x2: -sin(x1) + u
design:
  method: lyapunov_redesign
  nominal:
    control: sin(x1) - x1 - x2
    lyapunov: 1.5*x1**2 + x1*x2 + x2**2
  uncertainty:
    bound: 0.4
    mode: sign
simulation:
  x0: [1.0, 0.0]
  t_final: 10
  disturbance: 0.3*sin(3*t)*cos(x1)
