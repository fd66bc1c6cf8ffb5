# The thesis's random terrain inputs (Table 5.2): L = 10 m, U = 0.1 m, P_max = 0.05 m,
# seed 36563; borders and the 3 m x 3 m start corner at 1.0 m; one third rock (Eq. 2.1).
# The start and goal are the thesis's wheel-one points (1.9, 2.625) -> (4.9, 2.625) moved to
# the body centroid.
name: mars_random
kind: random
L: 10.0
U: 0.1
P_max: 0.05
seed: 36563
start: {x: 1.617, y: 2.5, yaw: 0.0}
goal: {x: 4.9, y: 2.625}
