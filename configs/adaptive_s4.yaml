# Active study: local HPF skyhook with adaptive stiffness (thesis Eq. 5.18-5.25, Fig. 5.11):
#   F_c,i = -K_l G_HPF(s) z'_v,i + kappa |z'_v,i| z_D,i,  f_c = 0.23 Hz (thesis 6.5),
# with the airspring in parallel with layout S4 (hydraulic-device equivalent k1 - (b2 | (b1 - c1))), ideal actuators ("F&S4").
# Nonlinear: the stochastic indices come from a seeded time-domain simulation (railopt.analysis.timesim:
# T_sim seconds after a 20 s warm-up, seed sim_seed, control variate on the linear kappa = 0 loop),
# reported with their sampling error (J1*_se_pct_g); the gradient indices by simulating the gradient
# with the nonlinearity. Minimises (J1sup, J3, J2) with NSGA-II over the layout parameters, K_l and kappa.
# Default gains: a stable design that improves J1sup on passive S0 (3.596 %g).
name: adaptive_s4
vehicle: {base: reference}
layout: {type: S4, b1: 2000, c1: 3.0e4, b2: 500}
strategy: {type: local_skyhook_as, K_l: 3.0e4, f_c: 0.23, kappa: 1.0e6, T_sim: 120, sim_seed: 1}
actuator: {type: ideal}
free:
  layout.b1: {min: 10, max: 1.0e5, scale: log}
  layout.c1: {min: 100, max: 1.0e6, scale: log}
  layout.b2: {min: 10, max: 1.0e5, scale: log}
  strategy.K_l: {min: 1.0e3, max: 2.0e5, scale: log}
  strategy.kappa: {min: 1.0e4, max: 1.0e8, scale: log}
objectives: [J1sup, J3, J2]
# Refinement: DE 24 x 16 and the SLSQP polish from four starts in distinct basins (two starts found
# different basins per seed); three seeds then agree to 1e-7 % on criteria I-III.
optimizer: {algorithm: nsga2, pop: 24, gens: 10, refine: {pop: 24, gens: 16, polish: 100, starts: 4}}
seed: 1
