# expect: kind | allowed: vertical, lateral
kind: plan
