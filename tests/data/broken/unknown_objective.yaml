# expect: objectives | allowed: J1sup
layout: {type: S2}
objectives: [J1sup, J5]
