mission: place_on_wall
description: >
  The paper's aerial manipulation (IV-C), from the floor: pick the plate from its stand with both arms,
  take off, find the ArUco marker on the wall with the head's stereo camera, approach it while the arms
  keep the plate's face parallel to the wall, push until contact (stall), hold, release, back away,
  fly home and land on the feet. Move the marker with --set marker_x=... (marker_y, marker_z).
world: wall
world_params:
  marker: {id: "${wall_marker}", size: 0.10, position: ["${marker_x}", "${marker_y}", "${marker_z}"]}
  wall: "${wall}"
  plate: {position: ["${plate_x}", "${plate_y}", 0.189], size: [0.16, 0.14, 0.06], mass: 0.06}
params:
  marker: 7           # the ArUco id the mission looks for
  wall_marker: 7      # the id printed on the wall (another id: the marker is absent)
  wall: true          # false: the marker hangs with no wall behind it
  plate_x: 0.21       # the plate on its stand, centre (its top 0.219 m above the floor)
  plate_y: 0.0
  marker_x: 1.5
  marker_y: 0.0
  marker_z: 1.2
  cruise: 1.3
steps:
  - pick: {object: plate}
    timeout: 30
  - transform: {to: air, height: "${cruise}"}
    name: takeoff
    timeout: 20
  - place_on_wall: {marker: "${marker}", standoff: 0.35, hold: 3.0}
    name: place
    timeout: 120
  - fly: {to: [0.0, 0.0, "${cruise}"], yaw: 0}
    name: home
    timeout: 40
  - transform: {to: leg}
    name: land
    timeout: 30
