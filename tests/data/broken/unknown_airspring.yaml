# expect: vehicle.airspring | allowed: nishimura
vehicle: {airspring: rubber}
