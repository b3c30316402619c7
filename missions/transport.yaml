mission: transport
description: >
  The paper's object transportation (IV-C): pick the box on the floor with both arms (IK from its
  position), transform to the heel wheels, turn about yaw, drive forward, and transform to stand on
  the feet, still holding the box. Move the box with --set box_x=... (box_y), change the turn with
  --set turn=... and the distance with --set distance=....
world: transport
world_params:
  box: {position: ["${box_x}", "${box_y}"], size: [0.12, 0.14, 0.22], mass: 0.1}
params:
  box_x: 0.19
  box_y: 0.0
  turn: 90
  distance: 1.0
  speed: 0.3
steps:
  - pick: {object: box, lift: 0.06}
    timeout: 30
  - transform: {to: wheel}
    name: to_wheels
    timeout: 20
  - drive: {yaw: "${turn}"}
    name: turn
    timeout: 30
  - drive: {distance: "${distance}", speed: "${speed}"}
    name: forward
    timeout: 30
  - transform: {to: leg}
    name: to_feet
    timeout: 20
