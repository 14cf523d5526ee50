# Lateral study (thesis Ch. 8): the passive bogie. Set A primary (Cooperrider bogie, DYTSI values),
# no active control and no network. The conflict of a conventional primary: the longitudinal (yaw)
# stiffness k_px that stabilises the wheelsets makes them fight the track in curves.
# Minimises the peak longitudinal creep force through the curve over the primary stiffnesses,
# subject to the same stability requirement as the active studies (least damping >= 0.05 over 5-55 m/s).
name: lateral_passive
kind: lateral
vehicle: {base: lateral_reference}
layout: {type: none}
strategy: {type: passive}
actuator: {type: ideal}
track:
  V: 55
  Omega: 6.0e-8
  curve: {R: 1000, transition: 100, cant_deficiency: 0.65}
  speeds: {min: 5, max: 55, n: 11}
free:
  vehicle.k_px: {min: 1.0e5, max: 3.0e7, scale: log}
  vehicle.k_py: {min: 1.0e5, max: 3.0e7, scale: log}
objectives: [creep]
constraints: {zeta_min: {min: 0.05}}
optimizer: {algorithm: ga, pop: 24, gens: 12}
seed: 1
output: results/lateral_passive
