# expect: optimizer.pop | whole number >= 4
optimizer: {pop: 2}
