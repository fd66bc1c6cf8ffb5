# The simulator's full record of one model step (rocker_bogie_sim_msgs/msg/PhysicsStep): every
# step, not only what was published on the live topics. SI units, REP-103.
builtin_interfaces/Time stamp        # simulated time at the end of the step
float64 dt                           # s, the step's length (shrinks with speed)
geometry_msgs/Pose pose              # base_link (body centroid) in map
float64 roll                         # rad, base_link roll, pitch, yaw (fixed-axis XYZ)
float64 pitch                        # rad, nose down positive
float64 yaw                          # rad
float64 speed                        # m/s, forward
float64 lateral_velocity             # m/s
float64 vertical_velocity            # m/s
float64 yaw_rate                     # rad/s
float64 rocker_left                  # rad, relative to the body; rocker_right = -rocker_left
float64 rocker_right                 # rad
float64 bogie_left                   # rad, relative to its rocker
float64 bogie_right                  # rad
WheelState[6] wheels                 # in WHEEL_NAMES order
float64 distance                     # m since the last reset
float64 work                         # J, motor work since the last reset
float64 energy                       # J, motor work plus braking energy
uint32 events                        # bits: side_lift 1, tipped 2, stop_hit 4, stalled 8, arrived 16, off_map 32, not_converged 64
string status                        # running, stalled, tipped, timeout, off_map, ...
