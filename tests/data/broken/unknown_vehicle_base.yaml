# expect: vehicle.base | allowed: 
vehicle: {base: tram}
