# expect: layout.network | joins elements k<i>, c<i>, b<i>
layout: {type: custom, network: "k1 - - c1"}
