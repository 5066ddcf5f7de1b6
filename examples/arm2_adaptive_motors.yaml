name: arm2_adaptive_motors
description: >
  The motor-driven two-link arm of arm2_motors (inertia matrix known) carrying an
  unknown load whose gravity torques g1, g2 are estimated: Slotine-Li adaptive tracking
  backstepped through the motor currents with one estimate and a tuning function.
coordinates: [q1, q2]
inputs: [v1, v2]
parameters:
  a: 2.6
  b: 0.8
  c: 0.64
  g1: {unknown: true, nominal: 15}
  g2: {unknown: true, nominal: 5}
inertia_matrix:
  - [a + 2*b*cos(q2), c + b*cos(q2)]
  - [c + b*cos(q2), c]
potential_energy: g1*sin(q1) + g2*sin(q1 + q2)
actuators:
  q1: {current: i1, inductance: 0.05, resistance: 1.2, torque_constant: 8}
  q2: {current: i2, inductance: 0.05, resistance: 1.5, torque_constant: 5}
design:
  method: robot_adaptive
  gains:
    Lambda: [5, 5]
    K: [20, 10]
    Kz: [5, 5]
    gamma: [20, 20]
simulation:
  parameters: {g1: 21.6, g2: 7.85}
  x0: [0.3, -0.2, 0, 0, 0, 0]
  t_final: 15
  reference: {q1: 0.8*sin(t), q2: 0.5*cos(0.7*t)}
