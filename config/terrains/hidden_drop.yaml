# A drop hidden behind a crest (the plateau of the thesis's terrains with the crevasse of its
# terrain V made deep and wide): flat rock rises 0.3 m over 1.5 m to a plateau whose crest is
# at x = 3.7 m; 0.4 m beyond it a crevasse 0.8 m wide and 0.4 m deep crosses the middle of the
# corridor (y in [1.8, 4.2] m), with rock on either side of it to pass by. The plateau falls
# back to the flat before the goal. From the start the mast camera sees the ramp and the crest,
# not the crevasse: a rover that plans on the true map knows it is there from the first
# look-ahead that reaches it; one that plans on what it sees (terrain_source sensed) finds it
# as it comes over the crest, and has to re-plan (docs/perception.md).
name: hidden_drop
kind: specified
size: [8.0, 6.0]
resolution: 0.05
soil: rock
main_feature: 1
start: {x: 1.0, y: 3.0, yaw: 0.0}
goal: {x: 7.0, y: 3.0}
features:
  - {type: plateau, x: 2.2, height: 0.3, up_base: 1.5, length: 2.4, down_base: 1.2}
  - {type: crevasse, x: 4.1, width: 0.8, depth: 0.4, y_min: 1.8, y_max: 4.2}
