# Rocky III with the prototype's mechanical stops (+/- 0.23 rad: the middle wheel can drop one
# radius into a crevasse, the front wheel one radius down a step; docs/model.md Sec. 19)
# and its real four-wheel steering (middle wheels fixed, thesis Fig. 1.16).
base: rocky3
name: rocky3_prototype
stop_min: -0.23
stop_max: 0.23
steering: four_wheel
