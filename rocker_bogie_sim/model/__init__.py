"""The thesis model: numba-compiled kernels over structured records, and a batched Python API
(``simulator.Simulator``) over them. Nothing below this package imports rclpy, messages or bag
libraries.

Frames are REP-103 (x forward, y left, z up, SI units) everywhere; the thesis's own frame
(Y up, Z lateral) is translated once, inside the functions that cite its equations.
"""
