# expect: optimiser | allowed: name, description
layout: {type: S2}
optimiser: {pop: 10}
