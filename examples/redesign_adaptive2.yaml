name: redesign_adaptive2
description: >
  Adaptive Lyapunov redesign with two inputs: a planar mass whose force inputs are coupled
  (fy also pushes x by half) and whose uncertainty theta1*px**2 + theta2*sin(vy) enters
  through the input channels, x' = f + G(x)[u + Omega(x) theta]. Nominal u0 = -Kx and
  V0 = x^T P x from LQR on the linearisation; u = u0 - Omega theta_hat, theta_hat' =
  Gamma Omega^T (L_G V0)^T.
states: [px, py, vx, vy]
inputs: [fx, fy]
parameters:
  theta1: {unknown: true, nominal: 0.0}
  theta2: {unknown: true, nominal: 0.0}
dynamics:
  px: vx
  py: vy
  vx: fx + theta1*px**2 + 0.5*(fy + theta2*sin(vy))
  vy: fy + theta2*sin(vy)
design:
  method: lyapunov_redesign
  uncertainty: adaptive
  gains:
    gamma: [2, 2]
simulation:
  parameters: {theta1: 0.8, theta2: -0.5}
  x0: [1.0, -0.5, 0, 0]
  t_final: 20
