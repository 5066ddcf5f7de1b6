name: arm2_motors
description: >
  Two-link arm in a vertical plane (the inertia matrix of arm2_pd) whose joints are
  driven by DC motors: L di/dt = -R i + v, joint torque K_t i (K_t includes the gear
  ratio). The inputs are the motor voltages; the states are the joint angles, their
  velocities and the motor currents. Slotine-Li tracking of a joint trajectory,
  backstepped through the currents.
coordinates: [q1, q2]
inputs: [v1, v2]
parameters:
  a: 2.6
  b: 0.8
  c: 0.64
  g1: 21.6
  g2: 7.85
inertia_matrix:
  - [a + 2*b*cos(q2), c + b*cos(q2)]
  - [c + b*cos(q2), c]
potential_energy: g1*sin(q1) + g2*sin(q1 + q2)
actuators:
  q1: {current: i1, inductance: 0.05, resistance: 1.2, torque_constant: 8}
  q2: {current: i2, inductance: 0.05, resistance: 1.5, torque_constant: 5}
design:
  method: robot_tracking
  gains:
    Lambda: [5, 5]
    K: [20, 10]
    Kz: [5, 5]
simulation:
  x0: [0.3, -0.2, 0, 0, 0, 0]
  t_final: 10
  reference: {q1: 0.8*sin(t), q2: 0.5*cos(0.7*t)}
