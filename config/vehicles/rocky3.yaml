# JPL's Rocky III as the thesis modelled it (Chottiner 1992, Table 5.2; docs/model.md Sec. 20).
# SI units. Symbols as in the thesis (Fig. 2.8-2.9, 3.1-3.3); "rocker" and "bogie" as in
# docs/model.md Sec. 2. Stops of +/- 1.0 rad are never reached ("no stops").
name: rocky3
a: 0.159          # m, bogie pivot to front axle
b: 0.0953         # m, bogie pivot to middle axle
e: 0.0937         # m, axle up to the pivot above it
d1: 0.124         # m, rocker pivot to bogie pivot
d2: 0.200         # m, rocker pivot to rear axle
track: 0.25       # m, thesis w: lateral distance between the wheel planes
body_length: 0.20 # m, l
body_width: 0.25  # m, thesis w
body_height: 0.05 # m, h
r: 0.0587         # m, tire radius
w_t: 0.025        # m, tire width
g: 3.68           # m/s^2, Mars
m_B: 2.0          # kg, body
rho: 2710.0       # kg/m^3, aluminium links
s: 0.0254         # m, square stock side
t_s: 0.00317      # m, square stock wall
m_w: 0.3          # kg, one wheel assembly
k_w: 600.0        # N/m, tire stiffness
stop_min: -1.0    # rad, bogie joint lower stop (thesis theta_min)
stop_max: 1.0     # rad, bogie joint upper stop (thesis theta_max)
steering: six_wheel
# Drive motors (assumed: the thesis gives none and its assumption 11 lets a motor give any
# torque). A DC gear motor per wheel: the torque falls linearly from the stall torque at rest to
# zero at the no-load speed. 0.6 N m is 10 N at the rim, over twice what friction lets a
# loaded tire carry (0.8 x ~5 N); 3 rad/s is 0.18 m/s on the ground, 3.5 times the cruise.
motor_stall_torque: 0.6   # N m
motor_no_load_speed: 3.0  # rad/s
