# expect: actuator.type | allowed: ideal
actuator: {type: hydraulic}
