# Terrain VI: a wider crevasse (0.4 m, wider than any axle spacing of Rocky III).
name: terrain_VI
kind: specified
size: [5.0, 5.0]
resolution: 0.01
soil: rock
main_feature: 0
start: {x: 1.5, y: 2.5, yaw: 0.0}
goal: {x: 4.0, y: 2.5}
features:
  - {type: crevasse, x: 2.5, width: 0.4, depth: 0.1}
