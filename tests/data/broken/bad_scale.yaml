# expect: free.layout.b1.scale | allowed: log, linear
layout: {type: S2}
free: {layout.b1: {min: 10, max: 1.0e5, scale: logarithmic}}
