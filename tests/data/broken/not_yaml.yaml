# expect: - | not valid YAML
layout: {type: S2
free: [oops
