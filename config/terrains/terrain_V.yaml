# Terrain V: a narrow crevasse (0.15 m, below Rocky III's smallest axle spacing of ~0.23 m),
# vertical walls; the main feature's depth is what --height overrides.
name: terrain_V
kind: specified
size: [5.0, 5.0]
resolution: 0.01
soil: rock
main_feature: 0
start: {x: 1.5, y: 2.5, yaw: 0.0}
goal: {x: 4.0, y: 2.5}
features:
  - {type: crevasse, x: 2.5, width: 0.15, depth: 0.1}
