# Passive study: airspring in parallel with layout S1 (thesis Fig. 5.12, Table 5.2).
# Minimises J1sup over the layout parameters (Section 6.1); k1 (and k2 in S6) fixed at k_e.
name: passive_s1
vehicle: {base: reference}
layout: {type: S1}
strategy: {type: passive}
free:
  layout.b1: {min: 10, max: 1.0e5, scale: log}
optimizer: {algorithm: ga, pop: 30, gens: 20}
seed: 1
