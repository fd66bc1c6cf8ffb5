"""What passes in and out of the ``Navigator`` (``autonomy``) at one control step: the
``Observation`` of the rover it decides on, the ``Action`` it takes, the look-ahead ``Request``
it may make and the ``Judgement`` of each candidate that answers it. The path_planner node
builds these from and into messages; ``mission.run_mission`` passes them in process.

Times are simulated seconds; positions m in the map frame; angles rad, REP-103.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .kinematics import (
    KIN_T,
    Q_BOGIE_L,
    Q_BOGIE_R,
    Q_PITCH,
    Q_ROCKER,
    Q_ROLL,
    Q_SIZE,
    Q_X,
    Q_Y,
    Q_YAW,
    Q_Z,
    _forward_kinematics_batch,
    pose_angles,
)
from .lookahead import Lead, Verdict
from .mass import mass_properties
from .planner import RayScan
from .records import model_record

__all__ = [
    "Observation",
    "Judgement",
    "judgements_of",
    "Request",
    "Action",
    "rover_seen",
    "straight_ahead",
    "CommandLink",
    "quiet_steps",
]


class CommandLink:
    """When the planner's command goes out to the rover in lockstep: a changed one at once, an
    unchanged one never again (the planner holds its command: the simulator's watchdog does not
    age it while the planner is in the barrier, ``ros.sync``'s ``holds``). The path_planner
    node sends through it, and ``mission.run_mission`` commands its rover through it, because a
    command's arrival is what starts a stalled rover again: both then restart it at the same
    moment."""

    def __init__(self):
        self.last: tuple | None = None  # (the command, simulated s it went out)

    def send(self, command: tuple, t: float) -> bool:
        """Whether ``command`` goes out at simulated time ``t`` (s): when it differs from the
        last one sent; remembered if it does."""
        if self.last is not None and self.last[0] == command:
            return False
        self.last = (command, t)
        return True


def rover_seen(vehicle, position, quaternion, rocker=0.0, bogie_left=0.0, bogie_right=0.0):
    """The rover as the planner sees it from a base_link pose (``position`` x, y, z in m,
    ``quaternion`` x, y, z, w: the ground truth or the odometry) and the joints' angles (rad:
    joint_states): the pose's (x, y) (m), wheel one's centre (x, y) (m) and the heading (rad),
    by the forward kinematics (Sec. 2.3) of ``kinematics.configuration_from_pose``. The
    path_planner node and ``mission.run_mission`` both see the rover through this, so they
    decide on the same numbers.

    It runs at every control step, so it takes the short way to the same bits: its
    normalisation and ``kinematics.pose_angles`` straight into the configuration array, and
    ``forward_kinematics``' kernel on it without rebuilding the model record or the batched
    ``Kinematics`` view, of which only wheel one's centre is wanted (test_autonomy holds it
    to ``forward_kinematics(configuration_from_pose(...))`` bit for bit)."""
    # configuration_from_pose's normalisation and angles (on floats: IEEE arithmetic as numpy's)
    q = np.asarray(quaternion, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    cfg = np.zeros((1, Q_SIZE))  # the steering angles 0
    cfg[0, Q_X], cfg[0, Q_Y], cfg[0, Q_Z] = position[0], position[1], position[2]
    yaw, cfg[0, Q_ROLL], cfg[0, Q_PITCH] = pose_angles(*q.tolist())
    cfg[0, Q_YAW] = yaw
    cfg[0, Q_ROCKER], cfg[0, Q_BOGIE_L], cfg[0, Q_BOGIE_R] = rocker, bogie_left, bogie_right
    kins = np.zeros(1, KIN_T)  # the kernel's type as a recarray's, without the recarray's cost
    _forward_kinematics_batch(_kinematics_model(vehicle), cfg, kins)
    w1 = kins["centres"][0, 0, :2]
    return (float(position[0]), float(position[1])), (float(w1[0]), float(w1[1])), float(yaw)


#: (vehicle, its model record) of the last ``rover_seen``: one vehicle a planner, every step.
_SEEN_MODEL: list = [None, None]


def _kinematics_model(vehicle):
    """The model record ``kinematics.forward_kinematics`` builds for ``vehicle`` (its mass
    properties, the default controller), kept for the vehicle last asked about."""
    if _SEEN_MODEL[0] is not vehicle:
        _SEEN_MODEL[:] = [vehicle, model_record(vehicle, mass_properties(vehicle))]
    return _SEEN_MODEL[1]


def quiet_steps(nav, obs: Observation, period: float) -> int:
    """How many of the next control steps (``period`` s apart) cannot change a decision of the
    ``Navigator`` ``nav``: its ``quiet_time`` at a bound on the rover's speed of three times the
    speed goal plus 0.02 m/s (wheel one swings ahead of the centre of gravity in a turn), less
    one. The path_planner node and ``mission.run_mission`` skip them alike."""
    if nav.goal is None:
        return 0
    bound = 3.0 * max(nav.planner.params.speed, 0.0) + 0.02
    return max(0, int(nav.quiet_time(obs, bound) / period) - 1)


def straight_ahead(wheel_one, yaw: float) -> tuple[float, float]:
    """The point (x, y, m) wheel one is held toward before the first plan gives it one: 1 m
    straight ahead of wheel one's centre on the heading ``yaw`` (rad)."""
    return (wheel_one[0] + math.cos(yaw), wheel_one[1] + math.sin(yaw))


@dataclass(frozen=True)
class Observation:
    """What the planner knows of the rover at simulated time ``t`` (s): its centre of gravity
    ``cg`` and wheel one's centre ``wheel_one`` (x, y, m), its heading ``yaw`` (rad) and
    forward ``speed`` (m/s), and ``state``: whatever the look-ahead starts from (the model's
    rover state where the simulator hands it over; None: the look-ahead starts from rest at
    the pose), passed through into requests untouched, and ``state_t`` (s) the time that
    state is of (its last model step's end, at or before ``t``)."""

    t: float
    cg: tuple[float, float]
    wheel_one: tuple[float, float]
    yaw: float
    speed: float
    state: Any = None
    state_t: float | None = None


@dataclass(frozen=True)
class Judgement:
    """The look-ahead's verdict on one candidate as the planner uses it: ``ok``, ``reason``,
    ``track`` (T, 3) of (simulated time s, x m, y m) predicted for the centre of gravity (for
    ok verdicts; its first point is where the candidate starts, at the lead's end),
    ``fail_at`` (x, y) m where a failed run failed, ``lead_failed``: the rover failed on the
    lead, before the candidate began; ``unknown_fraction`` / ``uncertain_fraction`` (0..1):
    how much of its footprint ran over terrain unseen or poorly seen (``Verdict``)."""

    ok: bool
    reason: str
    track: np.ndarray | None = None
    fail_at: tuple[float, float] | None = None
    lead_failed: bool = False
    unknown_fraction: float = 0.0
    uncertain_fraction: float = 0.0


def judgements_of(verdicts: Sequence[Verdict], t0: float) -> list[Judgement]:
    """The look-ahead's verdicts of a request whose state was the rover's at ``t0`` (s)."""
    out = []
    for v in verdicts:
        track = None
        if v.ok and v.path_time is not None and v.path.size:
            track = np.column_stack([t0 + v.path_time, v.path])
        fa = None
        if v.fail_at is not None and np.all(np.isfinite(v.fail_at)):
            fa = (float(v.fail_at[0]), float(v.fail_at[1]))
        out.append(
            Judgement(
                bool(v.ok),
                v.reason,
                track,
                fa,
                bool(v.lead_failed),
                float(v.unknown_fraction),
                float(v.uncertain_fraction),
            )
        )
    return out


@dataclass(frozen=True)
class Request:
    """A look-ahead the planner asks for: ``key`` (its number), made at ``t`` from the
    observation's ``state`` and pose ``start`` (x, y, yaw), the candidates ``targets`` (K, 2)
    m wheel one is to be driven at and their rays' ``headings`` (K,) rad, ``lead`` (or None),
    the forward ``speed_goal`` (m/s) to drive at, whether the rover is held until the
    answer (``blocking``), and ``arrive_radius`` (m): a candidate's run ends when wheel one's
    contact is this close to its target (the re-plan distance less ``LEG_OVERLAP``); ``seen``:
    the part of the sensed map to judge on (a ``sensors.sensed_patch.SensedPatch``; None: the
    terrain as given) and ``unknown_cells``, what to do with its unseen nodes; ``wave`` and
    ``order``: judge the candidates ``wave`` at a time in ``order`` (their indices) until a
    group holds a safe one (``lookahead.evaluate_candidates``; 0: all at once)."""

    key: int
    t: float
    state: Any
    start: tuple[float, float, float]
    targets: np.ndarray
    headings: np.ndarray
    lead: Lead | None
    speed_goal: float
    blocking: bool
    arrive_radius: float = 0.3
    seen: Any = None
    unknown_cells: str = "avoid"
    view: Any = None  # (terrain, variance) of the sensed map the request was made on
    wave: int = 0
    order: tuple[int, ...] | None = None


@dataclass(frozen=True)
class Action:
    """What the planner wants after an observation: drive at ``speed`` (m/s) with wheel one
    aimed at ``aim`` (x, y) m (``aim`` None: stand still, steering toward the last aim);
    ``request``: a look-ahead to send now; ``status``: (state, detail, is_error) when it
    changed (state one of idle, planning, following, homing, recovering, arrived, stopped);
    ``taken``: (scan, ray index, safe mask) when a ray was taken or a scan refused (for
    markers)."""

    speed: float = 0.0
    aim: tuple[float, float] | None = None
    request: Request | None = None
    status: tuple[str, str, bool] | None = None
    taken: tuple[RayScan, int | None, np.ndarray | None] | None = None
