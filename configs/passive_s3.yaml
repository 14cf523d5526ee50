# Passive study: airspring in parallel with layout S3 (thesis Fig. 5.12, Table 5.2).
# Minimises J1sup over the layout parameters (Section 6.1); k1 (and k2 in S6) fixed at k_e.
name: passive_s3
vehicle: {base: reference}
layout: {type: S3}
strategy: {type: passive}
free:
  layout.b1: {min: 10, max: 1.0e5, scale: log}
  layout.c1: {min: 1.0e2, max: 1.0e6, scale: log}
  layout.k2: {min: 1.0e3, max: 1.0e7, scale: log}
optimizer: {algorithm: ga, pop: 40, gens: 30}
seed: 1
