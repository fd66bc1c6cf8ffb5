# Terrain IV: a peak, up and immediately down (0.2 m bases).
name: terrain_IV
kind: specified
size: [5.0, 5.0]
resolution: 0.01
soil: rock
main_feature: 0
start: {x: 1.5, y: 2.5, yaw: 0.0}
goal: {x: 4.0, y: 2.5}
features:
  - {type: peak, x: 2.5, up_base: 0.2, down_base: 0.2, height: 0.1}
