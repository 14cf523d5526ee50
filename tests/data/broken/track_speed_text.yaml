# expect: track.V | expected a number
track: {V: fast}
