# Our reading of the thesis's specified terrain I (docs/model.md, Sec. 21): flat, then an
# up-ramp with a 0.2 m horizontal base, then a plateau at the hill's height to the end of the
# plot. The study raises the height (main feature) until the rover cannot get over.
name: terrain_I
kind: specified
size: [5.0, 5.0]
resolution: 0.01
soil: rock
main_feature: 0
start: {x: 1.5, y: 2.5, yaw: 0.0}
goal: {x: 4.0, y: 2.5}
features:
  - {type: up_ramp, x: 2.5, base: 0.2, height: 0.1}
