# Lateral study (thesis Ch. 8): active stability control by absolute yaw stiffness, tau_u = -K_u theta_w
# (ideal actuator, reaction on the bogie), on a soft primary: the longitudinal primary stiffness is a tenth
# of Set A's (yaw stiffness 0.28 MN m/rad instead of 2.80), so the steady curving penalty of the passive
# yaw stiffness falls tenfold and K_u must give the stability. No network (layout none): "K_u only".
# Minimises (design torque, peak longitudinal creep force through the curve) subject to a least damping
# ratio >= 0.05 over 5-55 m/s.
name: lateral_abs
kind: lateral
vehicle: {base: lateral_reference, k_px: 3.646e5}
layout: {type: none}
strategy: {type: absolute_stiffness, K_u: 3.2e6}   # about the least K_u for zeta_min = 0.05 (railopt.lateral.report)
actuator: {type: ideal}
track:
  V: 55
  Omega: 6.0e-8
  curve: {R: 1000, transition: 100, cant_deficiency: 0.65}
  speeds: {min: 5, max: 55, n: 11}
free:
  strategy.K_u: {min: 1.0e5, max: 2.0e7, scale: log}
objectives: [torque, creep]
constraints: {zeta_min: {min: 0.05}}
optimizer: {algorithm: nsga2, pop: 24, gens: 12}
seed: 1
output: results/lateral_abs
