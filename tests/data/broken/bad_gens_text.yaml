# expect: optimizer.gens | whole number >= 1
optimizer: {gens: many}
