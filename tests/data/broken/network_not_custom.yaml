# expect: layout.network | use layout.type: custom
layout: {type: S2, network: "k1 - c1"}
