# expect: vehicle.m_v | must be > 0
vehicle: {m_v: -38000}
layout: {type: S0}
