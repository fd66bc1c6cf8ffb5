# The thesis's recommended redesign (its Table 5.3, docs/model.md Sec. 20): all else as Rocky III.
base: rocky3
name: chottiner_1992_recommended
b: 0.120
d1: 0.150
d2: 0.174
e: 0.085
w_t: 0.075
track: 0.40
body_width: 0.40
stop_min: -0.5
stop_max: 0.5
# Drive motors (assumed: the thesis gives none and its assumption 11 lets a motor give any
# torque). A DC gear motor per wheel: the torque falls linearly from the stall torque at rest to
# zero at the no-load speed. 0.6 N m is 10 N at the rim, over twice what friction lets a
# loaded tire carry (0.8 x ~5 N); 3 rad/s is 0.18 m/s on the ground, 3.5 times the cruise.
motor_stall_torque: 0.6   # N m
motor_no_load_speed: 3.0  # rad/s
