"""The model's named codes: a rover's status, the event bits of a step, why a look-ahead limit
halted a run, and the steering modes. Each is an integer constant that the compiled kernels
use directly; the name tables (``STATUS``, ``EVENTS``, ``HALT_REASONS``) are built from them.
"""

from __future__ import annotations

__all__ = [
    "RUNNING",
    "REACHED",
    "STALLED",
    "TIPPED",
    "TIMEOUT",
    "OFF_MAP",
    "NO_PLACEMENT",
    "HALTED",
    "STATUS",
    "EVENT_SIDE_LIFT",
    "EVENT_TIPPED",
    "EVENT_STOP_HIT",
    "EVENT_STALLED",
    "EVENT_ARRIVED",
    "EVENT_OFF_MAP",
    "EVENT_NOT_CONVERGED",
    "EVENT_RATE_LIMITED",
    "EVENT_INTERFERENCE",
    "EVENTS",
    "HALT_NONE",
    "HALT_SIDE_LIFT",
    "HALT_STOP_HIT",
    "HALT_ROLL_LIMIT",
    "HALT_PITCH_LIMIT",
    "HALT_SLIP_LIMIT",
    "HALT_INTERFERENCE",
    "HALT_REASONS",
    "DESTINATION",
    "CURVATURE",
    "TURN_IN_PLACE",
    "WHEEL_ONE",
    "Mode",
]

#: Rover status (``ROVER_T.status``): driving; at the goal; stalled; tipped over; out of time;
#: off the map; no placement found; halted by a look-ahead limit.
RUNNING, REACHED, STALLED, TIPPED, TIMEOUT, OFF_MAP, NO_PLACEMENT, HALTED = range(8)
#: Status names by code.
STATUS = {
    RUNNING: "running",
    REACHED: "reached",
    STALLED: "stalled",
    TIPPED: "tipped",
    TIMEOUT: "timeout",
    OFF_MAP: "off_map",
    NO_PLACEMENT: "no_placement",
    HALTED: "halted",
}

#: Event bits of a step (``ROVER_T.events``): a side's wheels lifted; tipped over; a bogie at a
#: mechanical stop; stalled; arrived; off the map; the settle did not converge; the settle was
#: held at its rate bound; a part of the body or links touches the terrain.
EVENT_SIDE_LIFT = 1
EVENT_TIPPED = 2
EVENT_STOP_HIT = 4
EVENT_STALLED = 8
EVENT_ARRIVED = 16
EVENT_OFF_MAP = 32
EVENT_NOT_CONVERGED = 64
EVENT_RATE_LIMITED = 128
EVENT_INTERFERENCE = 256
#: Event bits by name.
EVENTS = {
    "side_lift": EVENT_SIDE_LIFT,
    "tipped": EVENT_TIPPED,
    "stop_hit": EVENT_STOP_HIT,
    "stalled": EVENT_STALLED,
    "arrived": EVENT_ARRIVED,
    "off_map": EVENT_OFF_MAP,
    "not_converged": EVENT_NOT_CONVERGED,
    "rate_limited": EVENT_RATE_LIMITED,
    "interference": EVENT_INTERFERENCE,
}

#: Why a look-ahead limit halted a run (``ROVER_T.halt_reason``), in the order they are checked.
(
    HALT_NONE,
    HALT_SIDE_LIFT,
    HALT_STOP_HIT,
    HALT_ROLL_LIMIT,
    HALT_PITCH_LIMIT,
    HALT_SLIP_LIMIT,
    HALT_INTERFERENCE,
) = range(7)
_HALT_NAMES = {
    HALT_NONE: "",
    HALT_SIDE_LIFT: "side_lift",
    HALT_STOP_HIT: "stop_hit",
    HALT_ROLL_LIMIT: "roll_limit",
    HALT_PITCH_LIMIT: "pitch_limit",
    HALT_SLIP_LIMIT: "slip_limit",
    HALT_INTERFERENCE: "interference",
}
#: Halt reason names indexed by code ("" for none).
HALT_REASONS = tuple(_HALT_NAMES[k] for k in range(len(_HALT_NAMES)))

#: Steering modes: wheel one aims at a goal point (Eq. 2.5-2.6); follow a path curvature (1/m,
#: + = left); yaw at a rate about the Ackerman pivot, no forward speed; hold wheel one's angle.
DESTINATION, CURVATURE, TURN_IN_PLACE, WHEEL_ONE = range(4)


class Mode:
    """Steering modes (the kernels use the module constants of the same values)."""

    DESTINATION = DESTINATION
    CURVATURE = CURVATURE
    TURN_IN_PLACE = TURN_IN_PLACE
    WHEEL_ONE = WHEEL_ONE
