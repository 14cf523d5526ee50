# expect: free.layout.k9 | allowed: layout.
layout: {type: S2}
free: {layout.k9: [1, 2]}
