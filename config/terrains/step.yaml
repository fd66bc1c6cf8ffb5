# A vertical step across the path on flat rock: the rover must climb a wall of `height`.
# Rocker-bogie rovers climb steps of 1.5 to 2 wheel diameters: the middle and rear wheels
# push the front wheel against the face and it climbs it on friction.
name: step
kind: specified
size: [5.0, 5.0]
resolution: 0.01
soil: rock
main_feature: 0
start: {x: 1.5, y: 2.5, yaw: 0.0}
goal: {x: 4.0, y: 2.5}
features:
  - {type: step, x: 2.5, height: 0.05}
