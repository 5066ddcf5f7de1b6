name: arm3
description: >
  Three-link planar arm moving in a horizontal plane (no gravity), uniform links
  with the centre of mass at mid-link. The six masses and centroidal inertias
  are unknown; the regressor's columns of m1 and I1 are the same function, so
  they merge into one base parameter I1 + m1*lc1**2 (five base parameters).
coordinates: [q1, q2, q3]
inputs: [tau1, tau2, tau3]
parameters:
  m1: {unknown: true, nominal: 1.0, sign: positive}
  m2: {unknown: true, nominal: 1.0, sign: positive}
  m3: {unknown: true, nominal: 1.0, sign: positive}
  I1: {unknown: true, nominal: 0.05, sign: positive}
  I2: {unknown: true, nominal: 0.05, sign: positive}
  I3: {unknown: true, nominal: 0.05, sign: positive}
  l1: 1.0
  l2: 0.8
  lc1: 0.5
  lc2: 0.4
  lc3: 0.25
kinetic_energy: >
  (m1/2*(lc1*q1_dot)**2 + I1/2*q1_dot**2
  + m2/2*((l1*sin(q1)*q1_dot + lc2*sin(q1 + q2)*(q1_dot + q2_dot))**2
          + (l1*cos(q1)*q1_dot + lc2*cos(q1 + q2)*(q1_dot + q2_dot))**2)
  + I2/2*(q1_dot + q2_dot)**2
  + m3/2*((l1*sin(q1)*q1_dot + l2*sin(q1 + q2)*(q1_dot + q2_dot)
           + lc3*sin(q1 + q2 + q3)*(q1_dot + q2_dot + q3_dot))**2
          + (l1*cos(q1)*q1_dot + l2*cos(q1 + q2)*(q1_dot + q2_dot)
           + lc3*cos(q1 + q2 + q3)*(q1_dot + q2_dot + q3_dot))**2)
  + I3/2*(q1_dot + q2_dot + q3_dot)**2)
potential_energy: 0
design:
  method: robot_adaptive
  gains:
    Lambda: 4
    K: [8, 6, 4]
    gamma: 1.0
simulation:
  parameters: {m1: 2.0, m2: 1.5, m3: 0.8, I1: 0.17, I2: 0.08, I3: 0.02}
  x0: [0, 0, 0, 0, 0, 0]
  t_final: 20
  reference: {q1: 0.5*sin(0.8*t), q2: 0.6*sin(0.6*t + 0.5), q3: 0.4*cos(t)}
