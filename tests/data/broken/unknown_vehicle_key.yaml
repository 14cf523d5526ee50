# expect: vehicle.mass | allowed: base, airspring, m_v
vehicle: {mass: 38000}
