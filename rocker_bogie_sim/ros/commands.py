"""Command subscriptions that account for every command: received, rejected, dropped.

A command can miss the node in two ways: DDS drops it from a full subscription queue (the
reader's KEEP_LAST history overwrites the oldest sample the executor has not taken yet), or
it is lost on the way. Fast DDS (rmw_fastrtps_cpp 8.4, Jazzy) reports neither as rmw's
``message_lost`` event for a reliable reader whose queue overflows (checked: 1,730 samples
overwritten, 0 events), so drops are counted from the publishers' sequence numbers, which
rmw hands over with every message (``publication_sequence_number`` of the message info):
each publisher numbers its samples 1, 2, 3, ..., so a jump from n to n + k means k - 1
samples never reached the callback.

rclpy's message info carries no publisher id, so the sequences of several publishers are
told apart by the closest lower last number (a new publisher starts a stream of its own).
With one publisher the count is exact; with several, crossing sequences can attribute a gap
to the wrong publisher, and the total stays right as long as the streams do not swap twice
between two messages of the same publisher. Samples published before this subscription
matched are not counted (they were never meant for it).
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Sequence

from rclpy.node import Node
from rclpy.subscription import Subscription

from ..errors import RockerBogieError
from . import qos

__all__ = [
    "CommandCount",
    "command_subscription",
    "CommandRefused",
    "velocity_goal",
    "steering_goal",
    "aim_goal",
]

#: The most publisher streams told apart; beyond it the one with the oldest number is forgotten.
MAX_STREAMS = 16
#: Wall seconds between two logged rejections (rclpy's own throttled log costs ~0.2 ms a call).
REJECT_LOG_PERIOD = 1.0


class CommandCount:
    """Counts of one node's commands (all its command topics together)."""

    def __init__(self) -> None:
        self.received = 0  # reached the callback
        self.rejected = 0  # reached it and were refused (NaN, out of range, malformed)
        self.dropped = 0  # published to this node and never reached it (queue overflow or lost)
        self.last_seq: int | None = None  # the last message's publication sequence number
        self._streams: dict[str, list[int]] = {}
        self._logged_at = -float("inf")
        self._unlogged = 0

    def reject(self, logger, what: str) -> None:
        """Count a rejected command and log why, at most once per REJECT_LOG_PERIOD (with the
        number rejected since the last log)."""
        self.rejected += 1
        now = time.monotonic()
        if now - self._logged_at < REJECT_LOG_PERIOD:
            self._unlogged += 1
            return
        more = f" ({self._unlogged} more rejected since the last report)" if self._unlogged else ""
        self._logged_at, self._unlogged = now, 0
        logger.warning(f"command rejected: {what}{more}")

    def note(self, topic: str, info: dict[str, Any] | None) -> None:
        """One message taken on ``topic`` with rmw's message info (a dict, as rclpy gives it)."""
        self.received += 1
        seq = (info or {}).get("publication_sequence_number")
        if not isinstance(seq, int) or seq <= 0:
            self.last_seq = None
            return  # this rmw does not number samples
        self.last_seq = seq
        last = self._streams.setdefault(topic, [])
        below = [k for k, s in enumerate(last) if s < seq]
        if not below:  # a new publisher (or one that restarted)
            if len(last) >= MAX_STREAMS:
                last.remove(min(last))
            last.append(seq)
            return
        k = max(below, key=lambda i: last[i])
        self.dropped += seq - last[k] - 1
        last[k] = seq

    def as_dict(self) -> dict[str, int]:
        return {
            "received_commands": self.received,
            "rejected_commands": self.rejected,
            "dropped_commands": self.dropped,
        }


def command_subscription(
    node: Node, msg_type, topic: str, callback: Callable[[Any], None], count: CommandCount
) -> Subscription:
    """Subscribe ``callback`` to ``topic`` with the COMMAND_SUB profile, counting every message
    taken and every one that was published to it and never arrived into ``count``."""

    def take(msg, info) -> None:
        count.note(topic, info)
        callback(msg)

    return node.create_subscription(msg_type, topic, take, qos.COMMAND_SUB)


# -- the goals the simulator takes ----------------------------------------------------------


class CommandRefused(RockerBogieError, ValueError):
    """A command outside what the rover takes; the message names the field and the range."""


def velocity_goal(v: float, w: float, max_speed: float, max_yaw_rate: float) -> dict[str, float]:
    """cmd_vel's linear.x ``v`` (m/s, in [0, ``max_speed``]) and angular.z ``w`` (rad/s, within
    +-``max_yaw_rate``) as the model's command: zero speed with a yaw rate turns in place, both
    zero stop."""
    if not (math.isfinite(v) and math.isfinite(w)):
        raise CommandRefused(f"cmd_vel linear.x = {v}, angular.z = {w}: must be finite")
    if not 0.0 <= v <= max_speed:
        raise CommandRefused(
            f"cmd_vel linear.x = {v:g} m/s: allowed [0, {max_speed:g}] (no reverse driving in the model)"
        )
    if abs(w) > max_yaw_rate:
        raise CommandRefused(
            f"cmd_vel angular.z = {w:g} rad/s: allowed [-{max_yaw_rate:g}, {max_yaw_rate:g}]"
        )
    if v == 0.0 and w == 0.0:
        return {"speed": 0.0, "curvature": 0.0}
    return {"speed": v, "yaw_rate": w}


def steering_goal(data: Sequence[float], max_speed: float, max_steer: float) -> dict[str, float]:
    """cmd_steering's [forward speed m/s in [0, ``max_speed``], wheel one's steering angle rad
    within +-``max_steer``] as the model's command."""
    if len(data) != 2:
        raise CommandRefused(f"cmd_steering needs 2 values [speed m/s, wheel one angle rad], got {len(data)}")
    v, d = data
    if not (math.isfinite(v) and math.isfinite(d)):
        raise CommandRefused(f"cmd_steering = [{v}, {d}]: must be finite")
    if not 0.0 <= v <= max_speed:
        raise CommandRefused(f"cmd_steering speed = {v:g} m/s: allowed [0, {max_speed:g}]")
    if abs(d) > max_steer:
        raise CommandRefused(
            f"cmd_steering wheel one angle = {d:g} rad: allowed [-{max_steer:g}, {max_steer:g}]"
        )
    return {"speed": v, "wheel_one_angle": d}


def aim_goal(data: Sequence[float], max_speed: float, terrain) -> tuple[float, tuple[float, float]]:
    """cmd_aim's [forward speed m/s in [0, ``max_speed``], x m, y m] as (speed, the aim point),
    the point on ``terrain``'s map."""
    if len(data) != 3:
        raise CommandRefused(f"cmd_aim needs 3 values [speed m/s, x m, y m], got {len(data)}")
    v, x, y = data
    if not all(map(math.isfinite, (v, x, y))):
        raise CommandRefused(f"cmd_aim = [{v}, {x}, {y}]: must be finite")
    if not 0.0 <= v <= max_speed:
        raise CommandRefused(f"cmd_aim speed = {v:g} m/s: allowed [0, {max_speed:g}]")
    if not terrain.contains(x, y):
        x0, x1, y0, y1 = terrain.bounds
        raise CommandRefused(
            f"cmd_aim point ({x:g}, {y:g}) m: off the map, x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}]"
        )
    return v, (x, y)
