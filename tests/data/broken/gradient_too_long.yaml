# expect: track.gradient.t_end | must be longer than start + duration (7 s)
track: {gradient: {start: 2.0, duration: 5.0, t_end: 4.0}}
