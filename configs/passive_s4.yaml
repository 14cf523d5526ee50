# Passive study: airspring in parallel with layout S4 (thesis Fig. 5.12, Table 5.2).
# Minimises J1sup over the layout parameters (Section 6.1); k1 (and k2 in S6) fixed at k_e.
name: passive_s4
vehicle: {base: reference}
layout: {type: S4}
strategy: {type: passive}
free:
  layout.b1: {min: 10, max: 1.0e5, scale: log}
  layout.c1: {min: 1.0e2, max: 1.0e6, scale: log}
  layout.b2: {min: 10, max: 1.0e5, scale: log}
optimizer: {algorithm: ga, pop: 40, gens: 30}
seed: 1
