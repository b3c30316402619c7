mission: waypoints
description: Take off, visit the four corners of a 1 m square with a yaw change at each, and land.
world: flat
params:
  cruise: 1.2
  speed: 0.4
steps:
  - transform: {to: air, height: "${cruise}"}
    timeout: 20
  - sequence:
      name: square
      steps:
        - fly: {to: [1.0, 0.0, "${cruise}"], yaw: 0, speed: "${speed}", hover: 2}
          name: corner_1
        - fly: {to: [1.0, 1.0, "${cruise}"], yaw: 90, speed: "${speed}", hover: 2}
          name: corner_2
        - fly: {to: [0.0, 1.0, "${cruise}"], yaw: 180, speed: "${speed}", hover: 2}
          name: corner_3
        - fly: {to: [0.0, 0.0, "${cruise}"], yaw: 0, speed: "${speed}", hover: 2}
          name: corner_4
    timeout: 90
  - transform: {to: leg}
    name: land
    timeout: 30
