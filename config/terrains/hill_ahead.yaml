# The path planner's test case (the thesis's Fig. 4.17 situation): a round hill straight
# between the start and the goal on flat rock. With a 2 m horizon, a view angle above
# 60 degrees and C_t below 0.15 the horizon-slope scan goes around it. Default mission terrain.
name: hill_ahead
kind: specified
size: [8.0, 5.0]
resolution: 0.05
soil: rock
main_feature: 0
start: {x: 1.0, y: 2.5, yaw: 0.0}
goal: {x: 6.5, y: 2.5}
features:
  - {type: mound, x: 4.0, y: 2.5, radius: 0.8, height: 0.3}
