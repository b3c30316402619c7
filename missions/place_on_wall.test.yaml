# Fault scenarios of place_on_wall.yaml (docs/testing.md): `mission test missions/place_on_wall.test.yaml`.
scenarios:
  - name: marker_moved
    description: The marker is 0.3 m further along the wall (+y) than the mission's parameters say.
    faults:
      - {kind: marker_moved, offset: [0.0, 0.3, 0.0], at: 0.0}
    expect:
      outcome: succeeded
      metrics: {placement_error: {max: 0.03}}
      standing: true
  - name: marker_occluded
    description: >
      Something covers the marker before the robot looks for it: the search turns a full circle
      without it, the step fails and the fallback lands the robot (still holding the plate).
    faults:
      - {kind: marker_occluded, on_enter: place}
    expect:
      outcome: failed
      path: [place, fallback/safe_stop/settle]
      message: not seen
      standing: true
  - name: camera_blackout
    description: The head camera goes black on takeoff; the search fails and the robot lands.
    faults:
      - {kind: camera_blackout, on_enter: takeoff}
    expect:
      outcome: failed
      path: [place, fallback/safe_stop/settle]
      message: not seen
      standing: true
  - name: adhesive_weak
    description: >
      The wall's adhesive holds only 0.2 N, less than the plate's weight: the plate is pressed on and
      bonds, slides down the wall once let go, and the step's check by motion capture fails it; the
      fallback lands the robot.
    faults:
      - {kind: adhesive_weak, hold: 0.2, on_enter: place}
    expect:
      outcome: failed
      path: [place, fallback/safe_stop/settle]
      message: slid or fell
      standing: true
