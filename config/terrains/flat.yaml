# Flat rock, 5 m x 5 m: the reference ground for checks (all joints zero, forces sum to weight).
name: flat
kind: specified
size: [5.0, 5.0]
resolution: 0.05
soil: rock
start: {x: 1.5, y: 2.5, yaw: 0.0}
goal: {x: 4.0, y: 2.5}
features: []
