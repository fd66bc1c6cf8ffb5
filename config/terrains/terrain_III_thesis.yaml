# Terrain III on the thesis's own mesh (Sec. 5.1): 0.1 m nodes and every length of the feature
# rounded down to the decimetre (heights and depths kept), so steps and walls span one
# 0.1 m cell. Use this one, not terrain_III (1 cm, vertical walls), to compare with the thesis.
name: terrain_III_thesis
kind: specified
size: [5.0, 5.0]
mesh: thesis
soil: rock
main_feature: 0
start: {x: 1.5, y: 2.5, yaw: 0.0}
goal: {x: 4.0, y: 2.5}
features:
  - {type: plateau, x: 2.5, up_base: 0.2, length: 0.15, down_base: 0.2, height: 0.1}
