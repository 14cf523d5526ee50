# Electromechanical secondary actuator (thesis 3.6, Eq. 3.77-3.81, Fig. 3.12-3.14). SI units.
# One lumped actuator per bogie (both sides of the vehicle together, Table 3.2 note), in
# parallel with the airspring, sized for a 10 kN peak force and a +/-5 cm stroke.
# Provenance: the thesis's Appendix C values are lost in extraction. "thesis" = stated in
# the thesis text; "sized" = chosen here for a 10 kN, +/-5 cm, ~0.25 m/s ball-screw drive
# with a ~3 kW permanent-magnet servo motor on a 300-600 V DC bus (catalogue-typical
# values), checked by tests/test_actuators.py: with the thesis's PI gains the force loop
# is stable, raises the force-tracking bandwidth over the open-loop unit-gain drive and
# lowers the sensitivity to the actuator velocity (Fig. 3.15-3.16).
n_sc: 1.5915e-3   # m/rad     screw pitch (lead 10 mm/rev / 2 pi); sized: 10 kN <-> 15.9 N m, 0.25 m/s <-> 1500 rpm, 50 mm stroke = 5 rev
J_m: 8.0e-4       # kg m^2    rotor (+ coupling, screw) inertia; sized (~3 kW, 16 N m servo motor); reflected inertance J_m/n_sc^2 = 316 kg
c_m: 2.0e-3       # N m s/rad motor viscous friction; sized (bearings, seals); reflected c_m/n_sc^2 = 790 N s/m
K_t: 2.5          # N m/A     motor torque constant; sized (high-voltage winding): 10 kN needs 6.4 A
K_emf: 2.5        # V s/rad   back-emf constant; sized: = K_t in SI units for a PM motor (390 V at 0.25 m/s)
R_arm: 1.5        # Ohm       armature resistance; sized (R i^2 = 60 W at 10 kN)
L_arm: 3.0e-3     # H         armature inductance; sized (electrical time constant 2 ms)
k_c: 2.0e8        # N/m       coupling stiffness, linear equivalent at the nut (k_c n_sc^2 = 507 N m/rad torsional); sized
m_sc: 10.0        # kg        screw and nut mass, concentrated; sized
k_sc: 2.0e7       # N/m       lead-screw axial stiffness in series with the end bushings; sized (rubber bushes dominate)
c_sc: 1.0e4       # N s/m     lead-screw and bushing friction/damping; sized
k_pc: 0.014       # V/N       PI force-loop proportional gain; thesis (Eq. 3.81)
T_ic: 0.08        # s         PI force-loop integral time; thesis (Eq. 3.81)
