# expect: layout.type | allowed: S0, S1
layout: {type: S9}
