# Passive study: airspring (thesis Fig. 5.12, Table 5.2).
# Minimises J1sup over the layout parameters (Section 6.1); k1 (and k2 in S6) fixed at k_e.
name: passive_s0
vehicle: {base: reference}
layout: {type: S0}
strategy: {type: passive}
# S0 has no layout parameters; the airspring orifice damping is the design variable.
free:
  vehicle.c_r: {min: 1.0e4, max: 4.0e5, scale: log}
optimizer: {algorithm: ga, pop: 20, gens: 10}
seed: 1
