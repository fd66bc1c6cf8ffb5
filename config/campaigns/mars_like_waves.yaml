# mars_like with the look-ahead judging the candidates two at a time in the planner's order of
# preference, stopping at the first group holding a safe one (autonomy lookahead_wave,
# docs/autonomy.md). The same seed and ranges as mars_like.yaml, so `rocker_bogie campaign
# compare` pairs the two campaigns mission by mission (docs/campaigns.md).
name: mars_like_waves
missions: 1000
seed: 1
terrain:
  kind: random
  L: 16.0                      # m, the plot's side
  U: 0.1                       # m, the mesh
  P_max: [0.03, 0.07]          # m, Eq. 2.1's largest random rise per node (uniform per mission)
  rock_fraction: [0.2, 0.5]    # the rest is sand
start: {x: 1.5, y: 1.5, yaw: toward_goal}
goal: {distance: 10.0, heading: [0.349, 1.222], margin: 1.0}   # m, rad (20-70 deg)
vehicle: rocky3
faults: ""
planner: {}
autonomy: {lookahead_wave: 2}   # the candidates judged 2 at a time, the planner's choice first
lookahead: {}
controller: {}
control_rate: 10.0             # planner decisions per simulated second
max_time: 600.0                # s of simulated time per mission
