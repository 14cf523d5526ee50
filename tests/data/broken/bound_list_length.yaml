# expect: free.layout.b1 | [min, max]
layout: {type: S2}
free: {layout.b1: [10, 100, 1000]}
