# A vehicle file without the body mass (for the broken-study corpus).
I_vy: 2.31e6
m_b: 2500.0
I_by: 2000.0
l_v: 9.5
l_b: 1.25
k_a: 3.0e5
k_s: 1.31e6
k_r: 6.2e5
c_r: 9.6e4
c_g: 1.0e4
b_g: 200.0
k_p: 5.4e6
c_p: 3.1e4
k_e: 2.5e6
c_b1: 1.2e4
