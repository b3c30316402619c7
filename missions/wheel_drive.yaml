mission: wheel_drive
description: >
  The paper's wheel experiment (IV-B): from standing on the feet, switch thrust support on and
  transform to the heel wheels, drive 2 m forward, stop, and transform back to stand on the feet.
world: flat
params:
  distance: 2.0
  speed: 0.6
steps:
  - transform: {to: wheel}
    name: to_wheels
    timeout: 15
  - drive: {distance: "${distance}", speed: "${speed}"}
    name: drive
    timeout: 30
  - transform: {to: leg}
    name: to_feet
    timeout: 15
