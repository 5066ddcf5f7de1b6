name: damping_chain3
description: >
  Nonlinear damping (docs/theory.md §11): backstepping for x1' = x2 + a*x1^2, x2' = x3,
  x3' = u with a bounded matched disturbance. Each alpha_i gets -kappa_i*|psi_i|^2*z_i,
  psi_i the disturbance's regressor in the z_i equation, so V' <= -c0*V + sum |delta|^2/(4*kappa_i)
  for a bounded disturbance on any state equation: V is ultimately below d/c0.
states: [x1, x2, x3]
inputs: [u]
parameters:
  a: 0.5
dynamics:
  x1: x2 + a*x1**2
  x2: x3
  x3: u
design:
  method: backstepping
  gains: {c: 1}
  damping: 0.2
simulation:
  x0: [0.3, 0, 0]
  t_final: 30
  disturbance: 0.3*sin(2*t) + 0.2
