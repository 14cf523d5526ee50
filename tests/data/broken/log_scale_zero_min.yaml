# expect: free.layout.c1.min | must be > 0 for a log scale
layout: {type: S2}
free: {layout.c1: {min: 0, max: 1.0e5, scale: log}}
