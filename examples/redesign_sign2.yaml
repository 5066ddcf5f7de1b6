name: redesign_sign2
description: >
  Robust Lyapunov redesign with two inputs, sign mode: a planar mass (force inputs coupled: fy
  also pushes x by half) with a matched disturbance delta in R^2, |delta| <= 0.5 (Euclidean).
  Nominal u0 = -Kx, V0 = x^T P x from LQR; w = G^T grad V0, u = u0 - 0.5 w/|w| (0 at w = 0).
states: [px, py, vx, vy]
inputs: [fx, fy]
dynamics:
  px: vx
  py: vy
  vx: fx + 0.5*fy
  vy: fy - 0.2*sin(py)
design:
  method: lyapunov_redesign
  uncertainty:
    bound: 0.5
    mode: sign
simulation:
  x0: [1.0, -0.5, 0, 0]
  t_final: 12
  disturbance: [0.3*sin(2*t), 0.35*cos(3*t)*cos(px)]
