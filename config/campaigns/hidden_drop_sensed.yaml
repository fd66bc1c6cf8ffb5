# The rover planning on what its mast camera sees (terrain_source sensed, docs/perception.md)
# on hidden_drop: the 0.4 m deep crevasse lies behind the crest. Every mission is the same
# world; only the stereo noise differs (a sensor seed drawn per mission). How often does the
# rover arrive, and does it ever drive into the drop? Run: rocker_bogie campaign run
# config/campaigns/hidden_drop_sensed.yaml --out runs/hidden_drop_sensed
name: hidden_drop_sensed
missions: 20
seed: 5
terrain: {kind: preset, name: hidden_drop}
perception:
  terrain_source: sensed
  sensor_noise: true
  camera_rate: 2.0                                   # frames per simulated second
  camera: {width: 160, height: 120, horizon: 3.0}    # a quarter of the default's pixels, 3 m
max_time: 600.0
