"""A user's controller, written the way a rover team would write one against any simulator
or robot: a pure-pursuit path follower (Coulter 1992) that takes nav_msgs/Odometry on
``odom`` and sends geometry_msgs/Twist on ``cmd_vel``. It knows nothing of rocker_bogie_sim.

Parameters: ``path`` (flat list of waypoints [x0, y0, x1, y1, ...], m, map frame),
``lookahead`` (m), ``speed`` (m/s), ``max_yaw_rate`` (rad/s), ``goal_tolerance`` (m).
Publishes ``follower/status`` (std_msgs/String, latched): "following", then "arrived".

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST python3 examples/pure_pursuit_follower.py \
        --ros-args -p path:="[2.5, 2.5, 6.5, 2.5]"
"""

from __future__ import annotations

import math
import sys

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from std_msgs.msg import String

LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


def lookahead_point(path, x, y, lookahead, start=0):
    """The first point at distance ``lookahead`` from (x, y) along the path's segments from
    segment ``start`` on (the circle-segment intersection furthest along), and the segment it
    is on; the path's end when the end is nearer than ``lookahead``."""
    for k in range(start, len(path) - 1):
        (x0, y0), (x1, y1) = path[k], path[k + 1]
        dx, dy = x1 - x0, y1 - y0
        fx, fy = x0 - x, y0 - y
        a = dx * dx + dy * dy
        b = 2.0 * (fx * dx + fy * dy)
        c = fx * fx + fy * fy - lookahead * lookahead
        disc = b * b - 4.0 * a * c
        if a == 0.0 or disc < 0.0:
            continue
        s = (-b + math.sqrt(disc)) / (2.0 * a)  # the intersection further along the segment
        if 0.0 <= s <= 1.0:
            return (x0 + s * dx, y0 + s * dy), k
    return path[-1], len(path) - 2


def pursuit_curvature(x, y, yaw, target):
    """Curvature (1/m, + = left) of the arc from the pose through ``target``: 2 y_r / L^2 with
    y_r the target's lateral offset in the rover frame and L its distance."""
    dx, dy = target[0] - x, target[1] - y
    lateral = -math.sin(yaw) * dx + math.cos(yaw) * dy
    dist2 = dx * dx + dy * dy
    return 0.0 if dist2 == 0.0 else 2.0 * lateral / dist2


class PurePursuitFollower(Node):
    def __init__(self, **kwargs):
        super().__init__("pure_pursuit_follower", **kwargs)
        flat = list(self.declare_parameter("path", [1.0, 0.0]).value)
        self.lookahead = self.declare_parameter("lookahead", 0.4).value
        self.speed = self.declare_parameter("speed", 0.07).value
        self.max_yaw_rate = self.declare_parameter("max_yaw_rate", 0.5).value
        self.goal_tolerance = self.declare_parameter("goal_tolerance", 0.1).value
        if len(flat) < 2 or len(flat) % 2:
            raise ValueError(f"path has {len(flat)} numbers: give x, y pairs")
        self.path = [(float(flat[i]), float(flat[i + 1])) for i in range(0, len(flat), 2)]
        self.segment = 0
        self.arrived = False
        self.cmd_pub = self.create_publisher(Twist, "cmd_vel", 5)
        self.status_pub = self.create_publisher(String, "follower/status", LATCHED)
        self.create_subscription(Odometry, "odom", self.on_odom, qos_profile_sensor_data)
        self.status_pub.publish(String(data="following"))

    def on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        cmd = Twist()
        if not self.arrived:
            goal = self.path[-1]
            if math.hypot(goal[0] - p.x, goal[1] - p.y) <= self.goal_tolerance:
                self.arrived = True
                self.status_pub.publish(String(data="arrived"))
            else:
                target, self.segment = lookahead_point(self.path, p.x, p.y, self.lookahead, self.segment)
                kappa = pursuit_curvature(p.x, p.y, yaw, target)
                cmd.linear.x = self.speed
                cmd.angular.z = max(-self.max_yaw_rate, min(self.max_yaw_rate, self.speed * kappa))
        self.cmd_pub.publish(cmd)  # zero once arrived: stand still


def main(args=None) -> int:
    rclpy.init(args=args)
    node = None
    try:
        node = PurePursuitFollower()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
