name: redesign_saturation2
description: >
  Robust Lyapunov redesign with two inputs, saturation mode (boundary layer |w| < epsilon): the
  planar mass of redesign_sign2 with a linear spring in y (so W = -x^T M x) and |delta| <= 0.5
  (Euclidean); u = u0 - 0.5 w/max(|w|, 0.05), so V0' <= -x^T M x + 0.5*0.05/4 and V0 ends in
  a computed level set.
states: [px, py, vx, vy]
inputs: [fx, fy]
dynamics:
  px: vx
  py: vy
  vx: fx + 0.5*fy
  vy: fy - 0.2*py
design:
  method: lyapunov_redesign
  uncertainty:
    bound: 0.5
    mode: saturation
    epsilon: 0.05
simulation:
  x0: [1.0, -0.5, 0, 0]
  t_final: 12
  disturbance: [0.3*sin(2*t), 0.35*cos(3*t)*cos(px)]
