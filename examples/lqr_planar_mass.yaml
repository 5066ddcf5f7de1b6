name: lqr_planar_mass
description: >
  A point mass in the plane, two force inputs (x, y positions and velocities): LQR with
  Q = I, R = I. Each axis is the double integrator, so K = [[1, 0, sqrt(3), 0],
  [0, 1, 0, sqrt(3)]] is the known answer.
states: [px, py, vx, vy]
inputs: [fx, fy]
dynamics:
  px: vx
  py: vy
  vx: fx
  vy: fy
design:
  method: lqr
  Q: 1
  R: 1
simulation:
  x0: [1.0, -0.5, 0, 0.3]
  t_final: 12
