mission: hover
description: >
  The paper's hovering experiment (IV-B): take off from the feet, hover 30 s at 1 m, land on the feet.
world: flat
params:
  height: 1.0
steps:
  - transform: {to: air, height: "${height}"}
    timeout: 20
  - fly: {to: [0.0, 0.0, "${height}"], tolerance: 0.02, hover: 30}
    name: hover
    timeout: 60
  - transform: {to: leg}
    name: land
    timeout: 30
