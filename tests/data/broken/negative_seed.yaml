# expect: seed | whole number >= 0
seed: -4
