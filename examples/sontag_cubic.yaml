name: sontag_cubic
description: >
  x' = -x**3 + u with the CLF V = x**2/2 (survey section 6, eq. 147): Sontag's
  universal formula gives u = x**3 - x*sqrt(x**4 + 1) and V' = -x**2*sqrt(x**4 + 1).
states: [x]
inputs: [u]
dynamics:
  x: -x**3 + u
design:
  method: sontag
  clf: x**2/2
simulation:
  x0: [2.0]
  t_final: 10
