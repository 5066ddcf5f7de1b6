name: arm2
description: >
  Two-link planar arm in a vertical plane, built from its kinetic and potential
  energies (point masses m1, m2 at the ends of links of lengths 1 and 0.8 m, plus
  uniform rods' rotational inertia). Both masses are unknown and start from wrong
  nominal values; Slotine-Li adaptive tracking of a smooth joint trajectory.
coordinates: [q1, q2]
inputs: [tau1, tau2]
parameters:
  m1: {unknown: true, nominal: 0.5, sign: positive}
  m2: {unknown: true, nominal: 2.0, sign: positive}
  l1: 1.0
  l2: 0.8
  g: 9.81
kinetic_energy: >
  m1/2*(l1*q1_dot)**2
  + m2/2*((-l1*sin(q1)*q1_dot - l2*sin(q1 + q2)*(q1_dot + q2_dot))**2
          + (l1*cos(q1)*q1_dot + l2*cos(q1 + q2)*(q1_dot + q2_dot))**2)
potential_energy: m1*g*l1*sin(q1) + m2*g*(l1*sin(q1) + l2*sin(q1 + q2))
design:
  method: robot_adaptive
  gains:
    Lambda: [5, 5]
    K: [10, 10]
    gamma: 2.0
simulation:
  parameters: {m1: 1.2, m2: 0.9}
  x0: [0.3, -0.2, 0, 0]
  t_final: 20
  reference: {q1: 0.8*sin(t), q2: 0.5*cos(0.7*t)}
