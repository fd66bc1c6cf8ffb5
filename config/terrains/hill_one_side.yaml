# The variant of terrain I whose hill lies under the left side only (the right side stays on
# flat ground): it rolls the rover, for track-width and tip-over studies (docs/model.md, Sec. 21).
name: hill_one_side
kind: specified
size: [5.0, 5.0]
resolution: 0.01
soil: rock
main_feature: 0
start: {x: 1.5, y: 2.5, yaw: 0.0}
goal: {x: 4.0, y: 2.5}
features:
  - {type: up_ramp, x: 2.5, base: 0.2, height: 0.1, y_min: 2.5}
