# Lateral study (thesis Ch. 8): absolute yaw stiffness K_u plus the passive network L2 in the longitudinal
# primary (one per side, in parallel with the soft k_px of lateral_abs): k1 - c1 - b1, bush, damper and
# inerter in series. Zero static stiffness and, below its resonance sqrt(k1/b1), an inertance: no force
# at a constant relative yaw angle or rate, so neither the steady curve nor the constant-rate part of the
# transition is penalised; near the resonance (tuned by the optimiser towards the kinematic frequency)
# it stiffens and damps the relative yaw. Free: K_u and the network.
name: lateral_abs_l2
kind: lateral
vehicle: {base: lateral_reference, k_px: 3.646e5}
layout: {type: L2, k1: 5.89e6, c1: 4.97e5, b1: 9.5e4}   # least-torque design of railopt.lateral.report
strategy: {type: absolute_stiffness, K_u: 1.6e6}
actuator: {type: ideal}
track:
  V: 55
  Omega: 6.0e-8
  curve: {R: 1000, transition: 100, cant_deficiency: 0.65}
  speeds: {min: 5, max: 55, n: 11}
free:
  strategy.K_u: {min: 1.0e4, max: 2.0e7, scale: log}
  layout.k1: {min: 1.0e5, max: 3.0e7, scale: log}
  layout.c1: {min: 1.0e3, max: 1.0e7, scale: log}
  layout.b1: {min: 1.0, max: 1.0e5, scale: log}
objectives: [torque, creep]
constraints: {zeta_min: {min: 0.05}}
optimizer: {algorithm: nsga2, pop: 32, gens: 20}
seed: 1
output: results/lateral_abs_l2
