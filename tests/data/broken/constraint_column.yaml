# expect: constraints.J9 | allowed: J1sup
constraints: {J9: {max: 3}}
