name: selective
description: >
  The survey's selective-cancellation example (eq. 144-146): x' = 2 cos x - x^3 + u.
  Keeping the helpful -x^3 gives u = -2 cos x - c x and V' = -c x^2 - x^4.
states: [x]
inputs: [u]
dynamics:
  x: 2*cos(x) - x**3 + u
design:
  method: backstepping
  cancellation: selective
  gains:
    c: 1
simulation:
  x0: [1.5]
  t_final: 10
