name: triangular2
description: >
  Two strict-feedback chains whose inputs enter triangularly (eq. 143): u1 also drives the
  second chain's last equation. Backstepping with known parameters tracks x1 -> sin t and
  x3 -> 0.5 (docs/plant-file.md §7: output list, one reference per output).
states: [x1, x2, x3, x4]
inputs: [u1, u2]
parameters:
  k: 0.5
dynamics:
  x1: x2 + k*sin(x1)
  x2: (2 + cos(x1))*u1 + x3*x1
  x3: x4 + x3**2
  x4: u2 + x1*u1 + x2*x4
output: [x1, x3]
design:
  method: backstepping
  gains:
    c: 2
simulation:
  x0: [0.2, 0, 0.1, 0]
  t_final: 10
  reference: {x1: sin(t), x3: 0.5}
