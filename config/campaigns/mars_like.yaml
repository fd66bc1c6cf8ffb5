# Mars-like campaign: 10 m missions on the thesis's random terrain (Eq. 2.1, Table 5.2 values
# at the centre of the ranges), from the flat 3 m x 3 m start corner toward a goal 10 m away
# in a direction drawn between 20 and 70 degrees. Run: rocker_bogie campaign run
# config/campaigns/mars_like.yaml --out runs/mars_like (docs/campaigns.md).
name: mars_like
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
autonomy: {}
lookahead: {}
controller: {}
control_rate: 10.0             # planner decisions per simulated second
max_time: 600.0                # s of simulated time per mission
