# expect: strategy.type | allowed: passive
layout: {type: S4}
strategy: {type: skyhook_magic}
