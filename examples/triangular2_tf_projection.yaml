name: triangular2_tf_projection
description: >
  Two triangular chains (eq. 143) with tuning functions and the projection onto the unknowns'
  bounds (docs/theory.md §10, §13): one estimate (a, b) for both chains and one tuning function
  tau running over the steps x1, x2, x3, x4 in design order. alpha_s uses the projected tuning
  function Proj(Gamma*tau_s) in place of Gamma*tau_s, and its cross terms' w_s is scaled by
  e_s = 1 - H(s+)*D+_s - H(s-)*D-_s, D+- the divided differences of g+-(tau) =
  (tau +- sqrt(tau^2 + m^2))/2 between tau_(s-1) and tau_s, so that
  Proj(Gamma*tau_n) - Proj(Gamma*tau_s) cancels exactly as Gamma*(tau_n - tau_s) does. The
  second chain's first step already holds the layers (its cross term with z2) and its second
  step differentiates them once: H(s) = max(0, s)^2, measured on the derivation. The estimate
  stays in its box widened by the boundary layer (a in [-1.3, 2.3], b in [-2.3, 1.3]) whatever
  the disturbance does, and V' <= -sum c_k z_k^2 + d given the true parameters in their bounds,
  with nonlinear damping bringing the disturbance on x1' and x3' into the claim.
states: [x1, x2, x3, x4]
inputs: [u1, u2]
parameters:
  a: {unknown: true, nominal: 0.0, bounds: [-1, 2]}
  b: {unknown: true, nominal: 0.0, bounds: [-2, 1]}
dynamics:
  x1: x2 + a*x1**2
  x2: u1
  x3: x4 + 0.5*x1 + a*x3 + b*x3**2
  x4: (1 + x3**2)*u2 + u1
output: x1
design:
  method: tuning_functions
  gains:
    c: 3
    gamma: 10
  adaptation: {modification: projection}
  damping: 0.5
simulation:
  parameters: {a: 0.8, b: -0.5}
  x0: [0.3, 0, 0.2, 0]
  t_final: 15
  reference: 0.5*sin(t)
  disturbance: {x1: 0.3*sin(2*t) + 0.2, x3: 0.2}
