"""Named QoS profiles, one place for all nodes (the pattern of tf2 static and nav2 map topics).

* LATCHED: terrain, maps, planner status - RELIABLE + TRANSIENT_LOCAL, depth 1, so a node or
  a recorder that starts late still gets the last message.
* STATE_PUB: high-rate state published RELIABLE (depth 10) so that reliable subscribers (bag
  recorders, tests) and best-effort ones both match; STATE_SUB: the sensor-data style
  subscription (BEST_EFFORT, depth 5) the nodes use for odom and joint states.
* COMMAND: steering/velocity goals and requests - RELIABLE, VOLATILE, depth 5.
* CLOCK: /clock - RELIABLE publisher, which rclpy's BEST_EFFORT time source matches.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["LATCHED", "STATE_PUB", "STATE_SUB", "COMMAND", "CLOCK"]

LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
STATE_PUB = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
STATE_SUB = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)
COMMAND = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE)
