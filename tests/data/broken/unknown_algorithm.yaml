# expect: optimizer.algorithm | allowed: ga, nsga2
optimizer: {algorithm: cmaes}
