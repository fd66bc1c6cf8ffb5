"""The rover's state and the step's records, as the compiled kernels take them.

``ROVER_T`` is one rover's whole state (SI units; per-wheel arrays in WHEEL_NAMES order), built
from its named parts (``ROVER_PARTS``), so a field exists only inside a part:

- ``state``: the physical state (configuration, contacts, speeds) and the stepping's own memory;
- ``command``: what the rover is told to do;
- ``totals``: the run's totals (distance, work, extremes, event counts);
- ``lookahead``: a look-ahead's limits and bookkeeping;
- ``window``: the feature window's tracking (``window.track_window_of``).

A new run (``Simulator.begin_run``) clears the totals, the bookkeeping and the window to
``RUN_START`` or zero (a window opened in the run before would otherwise be closed against the
new run's totals); a reset (``step.reset_rover``) leaves nothing of the run before but the
commands (test_determinism checks both). ``RECORD_T`` is one step's record (what
``Simulator.record`` returns, per rover); ``STEP_WORK_T`` a rover's scratch for a step.
"""

from __future__ import annotations

import numpy as np

from .contact import CONTACT_T
from .kinematics import KIN_T, Q_SIZE
from .motion import LATERAL_T
from .placement import PLACE_T
from .settle import PROBLEM_T, RESULT_T, WORK_T
from .traction import TRACTION_T
from .window import N_WINDOW

__all__ = ["ROVER_PARTS", "ROVER_T", "RUN_START", "RECORD_T", "STEP_WORK_T"]

_STATE = [
    ("q", "f8", (Q_SIZE,)),
    ("contact", CONTACT_T),
    ("traction", TRACTION_T),
    ("lateral", LATERAL_T),
    ("has_traction", "i8"),
    ("at_stop", "i8", (2,)),
    ("k_e", "f8"),
    ("start_z", "f8"),
    ("start_xy", "f8", (2,)),
    ("speed", "f8"),
    ("f_d", "f8"),
    ("time", "f8"),
    ("lat_vel", "f8"),
    ("vert_vel", "f8"),
    ("yaw_rate", "f8"),
    # where and when the rover last made progress (the stall clock, ``step._commit``)
    ("ref_xy", "f8", (2,)),
    ("ref_yaw", "f8"),
    ("ref_time", "f8"),
    ("drive_time0", "f8"),  # run time the startup of Eq. 3.12 counts from (s)
    ("unsupported_time", "f8"),
    ("last_dt", "f8"),
    ("wheel_rate", "f8", (6,)),
    ("wheel_angle", "f8", (6,)),
    ("status", "i8"),
    ("rest_converged", "i8"),
    ("accel_prev", "f8"),
    ("travel_prev", "f8"),
    ("limit_prev", "i8"),
    ("resting", "i8"),
    ("rest_time", "f8"),
    # stalled rests since the last progress (a look-ahead's stall_rests)
    ("rests_since_progress", "i8"),
    # this step's mask of the body's and links' parts against the terrain (``interference``)
    ("interference", "i8"),
]

_COMMAND = [
    ("mode", "i8"),
    ("goal", "f8", (2,)),
    ("curvature", "f8"),
    ("cmd_yaw_rate", "f8"),
    ("wheel_one", "f8"),
    ("speed_min", "f8"),
    ("speed_max", "f8"),
    # x (m) where the feature's first and last nodes are (NaN: no window), kept over resets
    ("window", "f8", (2,)),
]

_TOTALS = [
    ("distance", "f8"),
    ("work_drive", "f8"),
    ("work_brake", "f8"),
    ("work_resistance", "f8"),
    ("max_roll", "f8"),
    ("max_pitch", "f8"),
    ("min_normal", "f8"),
    ("max_sinkage", "f8"),
    ("stop_steps", "i8"),
    ("first_stop_time", "f8"),
    ("side_lift_steps", "i8"),
    ("not_converged", "i8"),
    ("rate_limited", "i8"),
    ("steps", "i8"),
    ("events", "i8"),  # every event bit raised over the run (``codes.EVENTS``)
    # the parts that touched the terrain over the run, the steps and the first time they did,
    # the deepest point
    ("interference_parts", "i8"),
    ("interference_steps", "i8"),
    ("first_interference_time", "f8"),
    ("interference_depth", "f8"),
    ("interference_point", "f8", (3,)),
]

_LOOKAHEAD = [
    ("time_limit", "f8"),
    ("slip", "f8"),
    ("steer_max", "f8", (6,)),
    ("halt_reason", "i8"),
    ("fail_xy", "f8", (2,)),
    ("stall_rests", "i8"),
    ("stall_limit", "i8"),
    ("limited_steps", "i8"),
    # look-ahead steps retaken in refined steps, and the model steps that took beyond one per
    # base step (``step._step_refined``)
    ("refined_steps", "i8"),
    ("refined_extra", "i8"),
]

_WINDOW = [
    # the phase (0 before wheel one reaches the feature's first node, 1 on the feature, 2 once
    # every wheel is past its last), and the run's totals when it opened and closed
    # (``window.WINDOW_FIELDS``)
    ("window_phase", "i8"),
    ("window_open", "f8", (N_WINDOW,)),
    ("window_close", "f8", (N_WINDOW,)),
]

_PARTS = {"state": _STATE, "command": _COMMAND, "totals": _TOTALS, "lookahead": _LOOKAHEAD, "window": _WINDOW}

#: ROVER_T's field names by part, each field in exactly one part.
ROVER_PARTS = {part: tuple(field[0] for field in fields) for part, fields in _PARTS.items()}

#: One rover's state: the parts' fields, in the order of ``ROVER_PARTS``.
ROVER_T = np.dtype([field for fields in _PARTS.values() for field in fields])

#: A new run's values of the totals, the bookkeeping and the window where they are not zero (the
#: window's phase: ``window.WINDOW_BEFORE``, 0; the next step's ``track_window_of`` opens it
#: again if wheel one is on the feature).
RUN_START = {
    "window_open": np.nan,
    "window_close": np.nan,
    "min_normal": np.inf,
    "first_stop_time": np.nan,
    "first_interference_time": np.nan,
    "interference_point": np.nan,
    "time_limit": np.inf,
    "fail_xy": np.nan,
}

_REC_SCALARS = (
    "time",
    "x",
    "y",
    "z",
    "roll",
    "pitch",
    "yaw",
    "level_yaw",
    "level_roll",
    "body_pitch",
    "speed",
    "lateral_velocity",
    "vertical_velocity",
    "yaw_rate",
    "rocker_left",
    "rocker_right",
    "bogie_left",
    "bogie_right",
)
_REC_WHEELS = (
    "steering",
    "normal_force",
    "contact_angle",
    "tractive_force",
    "sinkage",
    "resistance",
    "wheel_rate",
    "wheel_angle",
    "slip",
    "torque",
    "power",
)

#: One step's record (what ``Simulator.record`` returns, per rover).
RECORD_T = np.dtype(
    [(k, "f8") for k in _REC_SCALARS]
    + [(k, "f8", (6,)) for k in _REC_WHEELS]
    + [
        ("quaternion", "f8", (4,)),
        ("distance", "f8"),
        ("work", "f8"),
        ("energy", "f8"),
        ("events", "i8"),
        ("status", "i8"),
        ("interference", "i8"),
    ]
)

#: A rover's scratch for a step.
STEP_WORK_T = np.dtype(
    [
        ("settle", WORK_T),
        ("problem", PROBLEM_T),
        ("result", RESULT_T),
        ("place", PLACE_T),
        ("kin", KIN_T),
        ("xy", "f8", (6, 2)),
        ("angles", "f8", (6,)),
        ("speeds", "f8", (6,)),
        ("spins", "f8", (6,)),
        ("unit_speeds", "f8", (6,)),
        ("zeros", "f8", (6,)),
        ("inertia", "f8", (3, 3)),
        ("R", "f8", (3, 3)),
        ("statics", "f8", (4, 6)),
        ("depth", "f8", (1,)),
        ("where", "f8", (3,)),
        ("saved", ROVER_T),  # the state before a look-ahead step (``step._step_refined``)
    ]
)
