mission: walk
description: >
  The paper's thrust-assisted walking experiment (IV-B): walk 0.3 m forward on the feet with flight
  control helping (roll/yaw targets from the support foot, eq. 14–15; a_z clamped α_stable g < r̈_z < g,
  eq. 16), then stand still with the rotors stopped.
world: flat
params:
  distance: 0.3
  step_length: 0.03
steps:
  - walk: {distance: "${distance}", step_length: "${step_length}"}
    name: walk
    timeout: 40
