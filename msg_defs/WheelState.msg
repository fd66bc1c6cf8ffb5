# One wheel in one model step (rocker_bogie_sim_msgs/msg/WheelState). SI units, REP-103 map frame.
string name                          # front_left, middle_left, rear_left, front_right, middle_right, rear_right
float64 steering_angle               # rad, about the level frame's z axis
float64 spin_angle                   # rad since the last reset
float64 spin_rate                    # rad/s
float64 normal_force                 # N, contact force magnitude (Eq. 3.23-3.24)
float64 contact_angle                # rad, of the contact on the rim (Eq. 4.9-4.11)
geometry_msgs/Point contact_point    # m
float64 tractive_force               # N, along the rolling direction (Eq. 3.13-3.21)
float64 rolling_resistance           # N, Bekker (Eq. 3.17), 0 on rock
float64 sinkage                      # m (Eq. 3.17)
float64 lateral_slip                 # m in the step
float64 torque                       # N m, motor (Eq. 3.18)
float64 power                        # W, motor (Eq. 3.19) or braking (Eq. 3.22)
string soil                          # rock | sand | off_map
