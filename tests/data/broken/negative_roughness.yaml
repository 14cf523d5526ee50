# expect: track.Omega | must be > 0
track: {Omega: -1.1e-7}
