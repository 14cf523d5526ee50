# expect: constraints.J2.upper | allowed: min, max
constraints: {J2: {upper: 3.5}}
