# expect: reference.passive_optimum | allowed: passive, passive_J1sup
reference: {passive_optimum: 3.0}
