# Lateral study (thesis Ch. 8): absolute yaw stiffness K_u plus the passive network L1 in the longitudinal
# primary (one per side, in parallel with the soft k_px of lateral_abs): k1 - (c1 | b1), a bush k1 in series
# with a damper and an inerter in parallel. Zero static stiffness (no steady curving penalty); below
# sqrt(k1/b1) it acts as c1 in parallel with b1 (a viscous penalty c1 l_wx dkappa/dt in the transition),
# above it as the bush k1, with a dynamic stiffness above k1 near the resonance; b1 -> 0 gives the
# hydraulic yaw bush (k1 - c1). Free: K_u and the network.
name: lateral_abs_l1
kind: lateral
vehicle: {base: lateral_reference, k_px: 3.646e5}
layout: {type: L1, k1: 1.32e7, c1: 1.75e6, b1: 1.68e4}   # least-torque design of railopt.lateral.report
strategy: {type: absolute_stiffness, K_u: 1.0e4}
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
output: results/lateral_abs_l1
