name: redesign_nominal2
description: >
  Robust Lyapunov redesign with two inputs around a nominal law written in the file: a planar
  mass (fy also pushes x by half, and py feels -0.2 sin(py)) with a matched disturbance delta
  in R^2, |delta| <= 0.5 (Euclidean). The nominal pair cancels the coupling and the sine, so
  u0 puts each axis in x'' = -x - x', and V0 = x^T P x is its quadratic Lyapunov function
  (V0' = -|x|^2 along the nominal loop). Saturation mode: u = u0 - 0.5 w/max(|w|, 0.2),
  w = G^T grad V0; V0 ends in the printed level set.
states: [px, py, vx, vy]
inputs: [fx, fy]
dynamics:
  px: vx
  py: vy
  vx: fx + 0.5*fy
  vy: fy - 0.2*sin(py)
design:
  method: lyapunov_redesign
  nominal:
    control:
      - -px - vx - 0.5*(0.2*sin(py) - py - vy)
      - 0.2*sin(py) - py - vy
    lyapunov: 1.5*px**2 + px*vx + vx**2 + 1.5*py**2 + py*vy + vy**2
  uncertainty:
    bound: 0.5
    mode: saturation
    epsilon: 0.2
simulation:
  x0: [1.0, -0.5, 0, 0]
  t_final: 12
  disturbance: [0.3*sin(2*t), 0.35*cos(3*t)*cos(px)]
