mission: multimodal
description: >
  All three locomotion modes in one run: walk on the feet, transform to the heel wheels, drive up to a
  0.4 m barrier, take off from the wheels, fly over the barrier and land on the feet beyond it.
world: barrier
world_params:
  position: [2.0, 0.0]
  height: 0.4
params:
  cruise: 0.9
steps:
  - walk: {distance: 0.1, step_length: 0.03}
    timeout: 20
  - transform: {to: wheel}
    name: to_wheels
    timeout: 15
  - drive: {to: [1.2, 0.0], speed: 0.5}
    timeout: 20
  - transform: {to: air, height: "${cruise}"}
    name: takeoff
    timeout: 20
  - fly: {to: [2.9, 0.0, "${cruise}"], speed: 0.4}
    name: over_barrier
    timeout: 30
  - transform: {to: leg}
    name: land
    timeout: 30
