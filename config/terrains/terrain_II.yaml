# Terrain II: as terrain I with a 0.1 m base (steeper).
name: terrain_II
kind: specified
size: [5.0, 5.0]
resolution: 0.01
soil: rock
main_feature: 0
start: {x: 1.5, y: 2.5, yaw: 0.0}
goal: {x: 4.0, y: 2.5}
features:
  - {type: up_ramp, x: 2.5, base: 0.1, height: 0.1}
