# expect: layout.b1 | must be > 0
layout: {type: S2, b1: -5}
