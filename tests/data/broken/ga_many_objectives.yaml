# expect: optimizer.algorithm | allowed: nsga2
objectives: [J1sup, J2]
optimizer: {algorithm: ga}
