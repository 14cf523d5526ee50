# Quarter-vehicle study of thesis Ch. 4 (Fig. 4.1): the reference vehicle as it is.
# railopt qv builds m_qv = m_v/2 on the per-bogie airspring (Nishimura, Fig. 3.3a) in parallel
# with an ideal inerter b (default 0), bogie m_b, primary 2 k_p || 2 c_p, one wheel on the
# stochastic track (white velocity, 20 Hz low-pass) and the gradient of Eq. 3.89.
# Quarter-vehicle settings (b, m_qv, beta_m, k_s, c_r, k_a, ...) are given on the command line:
#   railopt qv eval --set b=440      railopt qv map b c_r      railopt qv optimise --free b,c_r
name: quarter_reference
vehicle: {base: reference, airspring: nishimura}
layout: {type: S0}
strategy: {type: passive}
output: results/quarter
