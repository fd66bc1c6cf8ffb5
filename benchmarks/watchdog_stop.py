"""The simulator's command watchdog: time and distance from the last command to standstill,
measured by the node (its telemetry's watchdog_stop_time_s / watchdog_stop_distance_m) and
worked from the traction law (ControllerParams: the brake force starts at m_t a_0 and grows
as exp(C_d t), so from v0 the rover stops T_b = ln(1 + C_d v0 / a_0) / C_d after braking
begins), for a few cruise speeds and timeouts on flat rock.

The node runs in this process (real_time_factor 5). Prints one JSON object. Run by hand
(``make bench``), never inside the tests.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time

import numpy as np

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

CASES = ((0.05, 0.5), (0.2, 0.5), (0.2, 1.0), (0.3, 0.5))  # (speed m/s, command_timeout s)


def law(ctrl, v0: float, timeout: float) -> dict:
    a0, cd = ctrl.startup_accel, ctrl.C_d
    tb = math.log(1.0 + cd * v0 / a0) / cd
    db = v0 * tb - a0 * (math.exp(cd * tb) - 1.0 - cd * tb) / cd**2
    return {"stop_time_s": timeout + tb, "stop_distance_m": v0 * timeout + db}


def run() -> dict:
    import rclpy
    from geometry_msgs.msg import Twist
    from rclpy.parameter import Parameter

    from rocker_bogie_sim.model.params import ControllerParams
    from rocker_bogie_sim.nodes.simulator import PARAMS, SimulatorNode
    from rocker_bogie_sim.ros import qos
    from rocker_bogie_sim.ros.runner import GuardedExecutor

    ctrl = ControllerParams(dt=PARAMS["time_step"].default)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    out = {"benchmark": "watchdog_stop", "terrain": "flat", "real_time_factor": 5.0, "results": []}
    try:
        for speed, timeout in CASES:
            params = dict(
                terrain="flat", real_time_factor=5.0, start_x=1.0, start_y=2.5, command_timeout=timeout
            )
            node = SimulatorNode(
                context=ctx,
                namespace="watchdog",
                parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
            )
            probe = rclpy.create_node("probe", context=ctx, namespace="watchdog")
            ex = GuardedExecutor(context=ctx)
            ex.add_node(node)
            ex.add_node(probe)
            pub = probe.create_publisher(Twist, "cmd_vel", qos.COMMAND)
            go = Twist()
            go.linear.x = speed
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and not (
                node.clock > 8.0 and float(node.sim.record()["speed"][0]) >= speed - 1e-3
            ):
                pub.publish(go)
                ex.spin_once(timeout_sec=0.01)
            cruise = float(node.sim.record()["speed"][0])
            while time.monotonic() < deadline and node.watchdog.stops == 0:
                ex.spin_once(timeout_sec=0.01)
            out["results"].append(
                {
                    "speed_mps": speed,
                    "command_timeout_s": timeout,
                    "cruise_speed_mps": cruise,
                    "stop_time_s": node.watchdog.stop_time,
                    "stop_distance_m": node.watchdog.stop_distance,
                    "traction_law": law(ctrl, cruise, timeout),
                }
            )
            ex.shutdown()
            node.destroy_node()
            probe.destroy_node()
    finally:
        ctx.try_shutdown()
    return out


def main() -> None:
    from domain_coordinator import domain_id

    with domain_id() as did:
        os.environ["ROS_DOMAIN_ID"] = str(did)
        out = run()
    out["machine"] = {
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "processor": platform.machine(),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
