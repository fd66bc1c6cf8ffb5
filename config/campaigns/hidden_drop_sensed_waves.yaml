# hidden_drop_sensed with the look-ahead judging the candidates two at a time in the planner's
# order of preference, stopping at the first group holding a safe one (autonomy lookahead_wave,
# docs/autonomy.md). The same seed, so `rocker_bogie campaign compare` pairs the two campaigns
# mission by mission.
name: hidden_drop_sensed_waves
missions: 20
seed: 5
terrain: {kind: preset, name: hidden_drop}
perception:
  terrain_source: sensed
  sensor_noise: true
  camera_rate: 2.0                                   # frames per simulated second
  camera: {width: 160, height: 120, horizon: 3.0}    # a quarter of the default's pixels, 3 m
autonomy: {lookahead_wave: 2}   # the candidates judged 2 at a time, the planner's choice first
max_time: 600.0
