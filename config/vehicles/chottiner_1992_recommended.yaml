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
