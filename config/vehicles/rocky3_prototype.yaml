# Rocky III with the prototype's mechanical stops (+/- 0.23 rad: the middle wheel can drop one
# radius into a crevasse, the front wheel one radius down a step; docs/model.md Sec. 19)
# and its real four-wheel steering (middle wheels fixed, thesis Fig. 1.16).
base: rocky3
name: rocky3_prototype
stop_min: -0.23
stop_max: 0.23
steering: four_wheel
# Drive motors (assumed: the thesis gives none and its assumption 11 lets a motor give any
# torque). A DC gear motor per wheel: the torque falls linearly from the stall torque at rest to
# zero at the no-load speed. 0.6 N m is 10 N at the rim, over twice what friction lets a
# loaded tire carry (0.8 x ~5 N); 3 rad/s is 0.18 m/s on the ground, 3.5 times the cruise.
motor_stall_torque: 0.6   # N m
motor_no_load_speed: 3.0  # rad/s
