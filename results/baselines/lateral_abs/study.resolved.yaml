name: lateral_abs
kind: lateral
description: ''
vehicle:
  base: lateral_reference
  m_w: 1022.0
  I_wz: 678.0
  m_b: 2918.9
  I_bz: 6780.0
  m_v: 22194.0
  l_wx: 1.074
  l_x: 0.62
  l_wy: 0.75
  r0: 0.425
  k_py: 1823000.0
  c_py: 0.0
  k_px: 364600.0
  k_sy: 364600.0
  c_sy: 58400.0
  k_bz: 4070000.0
  c_bz: 750000.0
  f11: 13500000.0
  f22: 11700000.0
  lam: 0.15
layout:
  type: none
strategy:
  type: absolute_stiffness
  K_u: 3500000.0
actuator:
  type: ideal
track:
  V: 55.0
  Omega: 6.0e-08
  eps: 0.008
  cuton: 1000.0
  curve:
    R: 1000.0
    transition: 100.0
    cant_deficiency: 0.65
    start: 0.5
    settle: 4.0
    dt: 0.005
  speeds:
    min: 5.0
    max: 55.0
    n: 11
    search_max: 150.0
free:
  strategy.K_u:
    min: 100000.0
    max: 20000000.0
    scale: log
objectives:
- torque
- creep
constraints:
  zeta_min:
    min: 0.05
reference: {}
optimizer:
  algorithm: nsga2
  pop: 8
  gens: 3
  dask: null
  checkpoint: true
  penalty: true
seed: 1
output: results/baselines/lateral_abs
