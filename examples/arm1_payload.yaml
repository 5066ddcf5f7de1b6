name: arm1_payload
description: >
  One-link arm (a pendulum hanging down at q1 = 0) carrying an unknown payload mp
  at its tip; the link itself is known. Slotine-Li adaptive tracking estimates mp
  starting from zero.
coordinates: [q1]
inputs: [tau]
parameters:
  mp: {unknown: true, nominal: 0.0}
  m: 1.0
  l: 0.6
  J: 0.12
  g: 9.81
kinetic_energy: (J + mp*l**2)/2*q1_dot**2
potential_energy: -(m*l/2 + mp*l)*g*cos(q1)
design:
  method: robot_adaptive
  gains:
    Lambda: 5
    K: 4
    gamma: 5
simulation:
  parameters: {mp: 0.8}
  x0: [0.2, 0]
  t_final: 15
  reference: {q1: sin(t)}
