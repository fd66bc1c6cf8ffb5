"""The model record: vehicle, mass properties, controller and run options as the kernels take
them, one ``MODEL_T`` record (the immutable half of MuJoCo's Model/Data split; the rovers'
state is ``rover_state.ROVER_T``).

Built once per (vehicle, controller, options) from the validated dataclasses in ``params.py``
and ``mass.py``; SI units throughout. Every record of the kernels keeps its fields 8-byte aligned
(flags are int64, 0 or 1): a field off its alignment made the compiled contact scan 60 %
slower. ``tire_travel`` is inf for the thesis's linear tire (no
rim bearing). Look-ahead limits (``limits``) are off unless a look-ahead asks for them.
"""

from __future__ import annotations

import math

import numpy as np

from .mass import MASS_T, MassProperties, mass_properties
from .params import CONTROLLER_FIELDS, ControllerParams, VehicleParams
from .soils import SAND_BEKKER

__all__ = ["MODEL_T", "model_record", "SIX_WHEEL", "FOUR_WHEEL", "TRACTION_THESIS", "TRACTION_OPTIMAL"]

SIX_WHEEL, FOUR_WHEEL = 0, 1
TRACTION_THESIS, TRACTION_OPTIMAL = 0, 1

_VEHICLE = (
    "a",
    "b",
    "d1",
    "d2",
    "e",
    "track",
    "half_track",
    "r",
    "w_t",
    "g",
    "k_w",
    "stop_min",
    "stop_max",
    "tire_travel",
    "rim_k",
    "ride_height",
    "body_length",
    "body_width",
    "body_height",
    "s",
)

MODEL_T = np.dtype(
    [(name, "f8") for name in _VEHICLE]
    + [
        ("steering_mode", "i8"),
        ("axles_x", "f8", (3,)),
        ("mass", MASS_T),
        ("m_t", "f8"),
        # each wheel's drive motor: stall torque (N m) and no-load speed (rad/s), inf: unlimited
        ("motor_torque", "f8"),
        ("motor_speed", "f8"),
        # drive faults per wheel (params.DRIVE_OK ...) and a faulty motor's torque limit (N m)
        ("drive_fault", "i8", (6,)),
        ("fault_torque", "f8", (6,)),
        # steering held at an angle (rad; NaN: it steers) and broken bogie stops (left, right)
        ("steer_stuck", "f8", (6,)),
        ("stop_broken", "i8", (2,)),
        # a soil forced under a tire: mu, Bekker n, k_c, k_phi (lb, in); NaN: the terrain's
        ("wheel_soil", "f8", (6, 4)),
        # the traction law (TRACTION_THESIS or TRACTION_OPTIMAL)
        ("traction_law", "i8"),
    ]
    + [(name, "f8") for name in CONTROLLER_FIELDS]
    + [
        ("hold_yaw", "i8"),
        # look-ahead limits: a run is halted at the first step that crosses one (``lookahead``)
        ("limits", "i8"),
        ("max_roll", "f8"),
        ("max_pitch", "f8"),
        ("max_slip", "f8"),
        ("allow_stop_hit", "i8"),
        ("allow_side_lift", "i8"),
        ("allow_interference", "i8"),
        ("rest_stall_time", "f8"),
        ("stall_rests", "f8"),
        ("refine_step", "f8"),
        ("refine_force", "f8"),
        # the sand of assumption 35's initial stiffness: Bekker n, k_c, k_phi (lb, in)
        ("stiffness_bekker", "f8", (3,)),
    ]
)

_CACHE: dict = {}


def fault_fields_into(rec, vehicle: VehicleParams) -> None:
    """The vehicle's faults (``VehicleParams.faults``) into a ``MODEL_T`` record's fault fields."""
    rec.drive_fault, rec.fault_torque = vehicle.drive_faults()
    rec.steer_stuck, rec.stop_broken = vehicle.steering_faults(), vehicle.broken_stops()
    rec.wheel_soil = vehicle.wheel_soils()


def model_record(
    vehicle: VehicleParams,
    mass: MassProperties | None = None,
    ctrl: ControllerParams | None = None,
    *,
    hold_yaw: bool = False,
    limits=None,
    stiffness_bekker=SAND_BEKKER,
) -> np.record:
    """The ``MODEL_T`` record of a vehicle, its mass properties and a controller (default
    ``ControllerParams()``). ``limits``: a ``lookahead.LookaheadParams`` whose attitude, slip,
    stop and side-lift limits halt a run, or None."""
    ctrl = ctrl or ControllerParams()
    key = (
        vehicle,
        None if mass is None else mass.record.tobytes(),
        ctrl,
        bool(hold_yaw),
        limits,
        tuple(stiffness_bekker),
    )
    rec = _CACHE.get(key)
    if rec is not None:
        return rec
    mass = mass or mass_properties(vehicle)
    rec = np.zeros(1, MODEL_T).view(np.recarray)[0]
    for name in _VEHICLE:
        if name in ("half_track", "ride_height", "rim_k", "tire_travel"):
            continue
        rec[name] = getattr(vehicle, name)
    rec.half_track, rec.ride_height, rec.rim_k = vehicle.half_track, vehicle.ride_height, vehicle.rim_k
    rec.tire_travel = math.inf if vehicle.tire_travel is None else vehicle.tire_travel
    rec.steering_mode = SIX_WHEEL if vehicle.steering == "six_wheel" else FOUR_WHEEL
    rec.axles_x = vehicle.nominal_axles_x[:3]
    rec.mass = mass.record
    rec.m_t = mass.total
    rec.motor_torque = math.inf if vehicle.motor_stall_torque is None else vehicle.motor_stall_torque
    rec.motor_speed = math.inf if vehicle.motor_no_load_speed is None else vehicle.motor_no_load_speed
    fault_fields_into(rec, vehicle)
    rec.traction_law = TRACTION_OPTIMAL if ctrl.traction_law == "optimal" else TRACTION_THESIS
    for name in CONTROLLER_FIELDS:
        rec[name] = getattr(ctrl, name)
    rec.hold_yaw = bool(hold_yaw)
    if limits is not None:
        rec.limits = True
        rec.max_roll, rec.max_pitch, rec.max_slip = limits.max_roll, limits.max_pitch, limits.max_slip
        rec.allow_stop_hit, rec.allow_side_lift = limits.allow_stop_hit, limits.allow_side_lift
        rec.allow_interference = limits.allow_interference
        rec.rest_stall_time = limits.rest_stall_time
        rec.stall_rests = limits.stall_rests
        rec.refine_step, rec.refine_force = limits.refine_step, limits.refine_force
    rec.stiffness_bekker = stiffness_bekker
    if len(_CACHE) > 256:
        _CACHE.clear()
    _CACHE[key] = rec
    return rec
