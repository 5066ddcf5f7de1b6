name: redesign_saturation
description: >
  Robust Lyapunov redesign, saturation mode (eq. 57-60): x1' = x2, x2' = u + delta with
  |delta| <= 0.5 + 0.5|x1|; nominal LQR, epsilon = 0.05: ultimately bounded.
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x2
  x2: u
design:
  method: lyapunov_redesign
  uncertainty:
    bound: 0.5 + 0.5*Abs(x1)
    mode: saturation
    epsilon: 0.05
simulation:
  x0: [1.5, 0.0]
  t_final: 15
  disturbance: 0.5*sin(2*t) + 0.4*x1*cos(t)
