# A uniform side slope: ground rising 15 degrees to the left (+y) across the whole plot, for
# roll, lateral slip and tip-over checks.
name: side_slope
kind: specified
size: [5.0, 5.0]
resolution: 0.05
soil: rock
start: {x: 1.5, y: 2.5, yaw: 0.0}
goal: {x: 4.0, y: 2.5}
features:
  - {type: tilt, slope_y_deg: 15.0, y0: 2.5}
