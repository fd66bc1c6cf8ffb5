"""rocker_bogie_sim: quasi-static simulation of a six-wheeled rocker-bogie rover.

``rocker_bogie_sim.model`` is the thesis model (numba-compiled kernels and a numpy API);
``rocker_bogie_sim.ros`` and ``rocker_bogie_sim.nodes`` are the only places that import rclpy or
message packages.
"""

__version__ = "0.1.0"
