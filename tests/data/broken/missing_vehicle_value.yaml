# expect: m_v | missing vehicle value
# file: incomplete.yaml
vehicle: {base: ../vehicles/incomplete.yaml}
layout: {type: S0}
