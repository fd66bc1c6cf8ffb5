"""The command watchdog of a velocity-controlled base, as diff_drive_controller has it
(``cmd_vel_timeout``, 0.5 s): when the last command is older than the timeout the speed goal
becomes zero and the rover brakes. It also measures what that costs: the time and the
distance from the last command to standstill. Plain Python (no rclpy): the simulator node
feeds it simulated time, the distance driven and the forward speed after every step.

In lockstep a command's writer may hold it (``ros.sync``: ``holds``): while the writer is in
the barrier the world cannot pass the writer's next round without it, so its last command
stands without being sent again, and the watchdog does not age it (``hold``). It ages from the
moment the writer leaves the barrier or is dropped from it, as if that were the command's last
arrival.
"""

from __future__ import annotations

import math

__all__ = ["CommandWatchdog", "STANDSTILL_SPEED"]

#: Forward speed (m/s) below which the rover counts as standing still.
STANDSTILL_SPEED = 1e-3


class CommandWatchdog:
    """``command(t, d)`` on every accepted command; ``expired(t, timeout)`` before every
    step (true once, when the last command has grown older than ``timeout`` s: brake now);
    ``observe(t, d, v)`` after every step; ``hold(held, t, d)`` before every step in lockstep
    (whether the last command's writer holds it). Times in simulated s, distances in m (the
    distance driven so far, as the model counts it), speeds in m/s."""

    def __init__(self) -> None:
        self.last_command_time = -math.inf
        self.last_command_distance = 0.0
        self.braking = True  # nothing commanded yet: the rover holds still
        self._measuring = False
        self.stops = 0  # watchdog stops of a moving rover measured so far
        self.stop_time = math.nan  # s from the last command to standstill, last watchdog stop
        self.stop_distance = math.nan  # m driven from the last command to standstill
        self.speed = 0.0  # the last forward speed observed, m/s
        self.held = False  # the last command's writer holds it (lockstep): it does not age

    def command(self, t: float, distance: float) -> None:
        self.last_command_time, self.last_command_distance = float(t), float(distance)
        self.braking = False
        self._measuring = False

    def hold(self, held: bool, t: float, distance: float) -> None:
        """Whether the last command is held at simulated time ``t`` (s; ``distance`` driven, m):
        while it is, it counts as arriving again at every step, so it ages from the last step
        at which it was held."""
        self.held = bool(held)
        if self.held and not self.braking:
            self.last_command_time, self.last_command_distance = float(t), float(distance)

    def expired(self, t: float, timeout: float) -> bool:
        if self.braking or t - self.last_command_time <= timeout:
            return False
        self.braking = True
        self._measuring = abs(self.speed) >= STANDSTILL_SPEED  # a rover already still is not measured
        return True

    @property
    def measuring(self) -> bool:
        """True while a watchdog stop is being measured (observe every step then)."""
        return self._measuring

    def expires(self, timeout: float) -> float:
        """The simulated time (s) at which the last command times out (inf while braked)."""
        return math.inf if self.braking else self.last_command_time + timeout

    def observe(self, t: float, distance: float, speed: float) -> None:
        self.speed = float(speed)
        if self._measuring and abs(speed) < STANDSTILL_SPEED:
            self._measuring = False
            self.stops += 1
            self.stop_time = float(t) - self.last_command_time
            self.stop_distance = float(distance) - self.last_command_distance

    def telemetry(self) -> dict[str, float | int | str]:
        state = (
            "stopping"
            if self._measuring
            else "braked"
            if self.braking
            else "held"
            if self.held
            else "commanded"
        )
        return {
            "watchdog": state,
            "watchdog_stops": self.stops,
            "watchdog_stop_time_s": self.stop_time,
            "watchdog_stop_distance_m": self.stop_distance,
        }
