# Terrain III: a hill short enough (0.15 m top) that it can touch the frame between the wheels
# ("interference"); the rover also comes down its far side.
name: terrain_III
kind: specified
size: [5.0, 5.0]
resolution: 0.01
soil: rock
main_feature: 0
start: {x: 1.5, y: 2.5, yaw: 0.0}
goal: {x: 4.0, y: 2.5}
features:
  - {type: plateau, x: 2.5, up_base: 0.2, length: 0.15, down_base: 0.2, height: 0.1}
