"""Vehicle parameters: one frozen dataclass, SI units, validated once on construction.

The symbols are the thesis's (Table 5.1/5.2, Figures 2.8-2.9 and 3.1-3.3), renamed as
docs/model.md Sec. 2 says: the thesis's "beam" is our *rocker* (long link on the body,
carries the rear wheel), its "rocker" is our *bogie* (short link carrying front and middle
wheels). Presets live in ``config/vehicles/*.yaml``; a YAML file may name a ``base`` preset
and override any field.

Parameter file layout (every key optional except where no base gives it)::

    base: rocky3          # optional: start from a preset
    name: my_rover
    a: 0.159              # m, bogie pivot to front axle (horizontal, angles zero)
    ...
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from ..errors import ConfigError, ParameterError
from ..resources import preset_file, presets
from .soils import ROCK, SAND

__all__ = [
    "WHEEL_NAMES",
    "MIDDLE",
    "VehicleParams",
    "SENSOR_FIELDS",
    "ControllerParams",
    "TRACTION_LAWS",
    "DRIVE_FAULTS",
    "BOGIE_NAMES",
    "parse_faults",
    "faults_text",
    "load_vehicle",
    "vehicle_presets",
    "read_yaml",
]

#: Wheel order used by every per-wheel array ``(..., 6)``: the thesis's wheels 1..6.
WHEEL_NAMES = ("front_left", "middle_left", "rear_left", "front_right", "middle_right", "rear_right")
#: The middle wheels (their axle is the quasi-Ackerman turn's axis, ``steering``).
MIDDLE = (1, 4)

_LEN = (0.0, 10.0)

#: Drive faults a wheel may have (``VehicleParams.faults``): ``ok``; ``free`` (no torque, the
#: wheel rolls freely: a dead motor with its gears disengaged); ``locked`` (the wheel does not
#: turn and is dragged: a seized motor or gear); ``torque_limit(T)`` (its motor gives at most
#: T N m, stall torque included).
DRIVE_FAULTS = ("ok", "free", "locked", "torque_limit")
DRIVE_OK, DRIVE_FREE, DRIVE_LOCKED, DRIVE_TORQUE_LIMIT = 0, 1, 2, 3
#: The bogies whose stop can break (``<bogie>.stop=broken``: that bogie turns past its stops).
BOGIE_NAMES = ("bogie_left", "bogie_right")


def parse_faults(spec: Any, source: str | None = None) -> tuple[tuple[str, str], ...]:
    """Faults as a sorted tuple of (key, fault) pairs, without ``ok`` entries.

    ``spec``: a mapping ``{"front_right.drive": "locked"}``, a sequence of such pairs or of
    ``"front_right.drive=locked"`` strings, such strings joined by commas, or None. Keys:
    ``<wheel>.drive`` (``WHEEL_NAMES``; one of ``DRIVE_FAULTS``, ``torque_limit(0.2)``: at
    most 0.2 N m), ``<wheel>.steering`` (``stuck(A)``: held at A rad, left positive),
    ``<wheel>.soil`` (``rock`` or ``sand`` under that tire, whatever the terrain's) and
    ``<bogie>.stop`` (``BOGIE_NAMES``; ``broken``). ParameterError names the entry and what
    is allowed."""
    if spec is None or spec == "" or spec == ():
        return ()
    if isinstance(spec, Mapping):
        items = list(spec.items())
    elif isinstance(spec, str):
        items = [s for s in spec.split(",") if s.strip()]
    else:
        try:
            items = list(spec)
        except TypeError:
            raise ParameterError("faults", spec, "a mapping of <wheel>.drive: fault", source) from None
    pairs: dict[str, str] = {}
    for item in items:
        if isinstance(item, str):
            key, sep, value = item.partition("=")
            if not sep:
                raise ParameterError("faults", item, "expects <wheel>.drive=<fault>", source)
        else:
            try:
                key, value = item
            except (TypeError, ValueError):
                raise ParameterError(
                    "faults", item, "expects (<wheel>.drive, <fault>) pairs", source
                ) from None
        key, value = str(key).strip(), str(value).strip().replace(" ", "")
        part, _, kind = key.partition(".")
        if part in BOGIE_NAMES:
            if kind != "stop" or value not in ("ok", "broken"):
                raise ParameterError(f"faults.{key}", value, f"a bogie's fault is {part}.stop=broken", source)
        elif part not in WHEEL_NAMES:
            raise ParameterError(
                "faults",
                key,
                f"must name a wheel ({', '.join(WHEEL_NAMES)}) or a bogie ({', '.join(BOGIE_NAMES)})",
                source,
            )
        elif kind == "drive":
            drive_fault(value, f"faults.{key}", source)  # validates
        elif kind == "steering":
            steering_fault(value, f"faults.{key}", source)
        elif kind == "soil":
            if value not in ("ok", "rock", "sand"):
                raise ParameterError(
                    f"faults.{key}", value, "a wheel's soil is rock or sand (ok: the terrain's)", source
                )
        else:
            raise ParameterError(
                f"faults.{key}",
                value,
                "a wheel's faults are <wheel>.drive, <wheel>.steering and <wheel>.soil",
                source,
            )
        if value == "ok":
            pairs.pop(key, None)
        else:
            pairs[key] = value
    return tuple(sorted(pairs.items()))


def faults_text(faults: Sequence[tuple[str, str]]) -> str:
    """``parse_faults``'s pairs as the text it reads: ``"key=fault,key=fault"`` ('' none)."""
    return ",".join(f"{key}={value}" for key, value in faults)


def steering_fault(value: str, name: str = "fault", source: str | None = None) -> float:
    """The angle (rad) a ``stuck(A)`` steering fault holds its wheel at; NaN for ``ok``."""
    if value == "ok":
        return math.nan
    if value.startswith("stuck(") and value.endswith(")"):
        try:
            angle = float(value[len("stuck(") : -1])
        except ValueError:
            angle = math.nan
        if math.isfinite(angle) and abs(angle) < 0.5 * math.pi:
            return angle
    raise ParameterError(name, value, "ok or stuck(A) with |A| < pi/2 rad", source)


def drive_fault(value: str, name: str = "fault", source: str | None = None) -> tuple[int, float]:
    """The code (``DRIVE_OK`` ...) and torque limit (N m; inf unless ``torque_limit(T)``) of
    a drive fault text."""
    if value in ("ok", "free", "locked"):
        return DRIVE_FAULTS.index(value), math.inf
    if value.startswith("torque_limit(") and value.endswith(")"):
        try:
            limit = float(value[len("torque_limit(") : -1])
        except ValueError:
            limit = math.nan
        if not (math.isfinite(limit) and limit >= 0.0):
            raise ParameterError(name, value, "torque_limit(T) takes a torque T >= 0 N m", source)
        return DRIVE_TORQUE_LIMIT, limit
    raise ParameterError(name, value, "one of ok, free, locked, torque_limit(T N m)", source)


@dataclass(frozen=True)
class _Spec:
    unit: str
    doc: str
    lo: float
    hi: float
    lo_open: bool = True  # lo excluded (strictly positive lengths)


#: Units, meaning and allowed range of every numeric field (lo excluded when lo_open).
VEHICLE_FIELDS: dict[str, _Spec] = {
    "a": _Spec("m", "bogie pivot to front axle, horizontal at zero angles", *_LEN),
    "b": _Spec("m", "bogie pivot to middle axle, horizontal at zero angles", *_LEN),
    "d1": _Spec("m", "rocker pivot (on the body) to bogie pivot, horizontal", *_LEN),
    "d2": _Spec("m", "rocker pivot to rear axle, horizontal", *_LEN),
    "e": _Spec("m", "vertical offset from an axle up to the pivot above it", *_LEN),
    "track": _Spec("m", "lateral distance between left and right wheel planes (thesis w)", *_LEN),
    "body_length": _Spec("m", "body length l (homogeneous box)", *_LEN),
    "body_width": _Spec("m", "body width (thesis uses w for both body and track)", *_LEN),
    "body_height": _Spec("m", "body height h", *_LEN),
    "r": _Spec("m", "tire radius", 0.0, 5.0),
    "w_t": _Spec("m", "tire width", 0.0, 5.0),
    "g": _Spec("m/s^2", "gravity (3.68 on Mars)", 0.0, 100.0),
    "m_B": _Spec("kg", "body mass", 0.0, 1.0e4),
    "rho": _Spec("kg/m^3", "density of the links' hollow square stock", 0.0, 1.0e5),
    "s": _Spec("m", "side of the hollow square stock", 0.0, 1.0),
    "t_s": _Spec("m", "wall thickness of the hollow square stock", 0.0, 1.0),
    "m_w": _Spec("kg", "mass of one wheel assembly (tire, drive and steering motors)", 0.0, 1.0e3),
    "k_w": _Spec("N/m", "tire stiffness", 0.0, 1.0e9),
    "stop_min": _Spec(
        "rad", "lower mechanical stop of the bogie joint (thesis theta_min)", -math.pi / 2, 0.0, lo_open=False
    ),
    "stop_max": _Spec(
        "rad", "upper mechanical stop of the bogie joint (thesis theta_max)", 0.0, math.pi / 2, lo_open=False
    ),
}
#: The mast camera's mount on the body (``rocker_bogie_sim.sensors.camera``): optional, with
#: defaults; no kernel reads them. The thesis puts the camera on the body on a platform that
#: sets its pitch (Sec. 4.4), lower than 0.5 m on a minirover.
SENSOR_FIELDS: dict[str, _Spec] = {
    "mast_height": _Spec(
        "m", "camera optical centre above the body centroid (base_link)", 0.0, 0.5, lo_open=False
    ),
    "mast_x": _Spec("m", "camera optical centre ahead of the body centroid", -1.0, 1.0, lo_open=False),
    "camera_tilt": _Spec(
        "rad",
        "camera pitch down from the body's x axis (the platform's pitch)",
        -math.pi / 2,
        math.pi / 2,
        lo_open=False,
    ),
}
STEERING_MODES = ("six_wheel", "four_wheel")


def _check_number(name: str, value: Any, spec: _Spec, source: str | None) -> float:
    if isinstance(value, bool):  # YAML's true/false: not 1.0 and 0.0
        raise ParameterError(name, value, f"a number in {spec.unit}, not true or false", source)
    if not isinstance(value, (int, float)):
        try:
            value = float(value)  # numeric strings from --set
        except (TypeError, ValueError):
            raise ParameterError(name, value, f"a number in {spec.unit}", source) from None
    v = float(value)
    lo_ok = v > spec.lo if spec.lo_open else v >= spec.lo
    if not math.isfinite(v) or not lo_ok or v > spec.hi:
        bracket = "(" if spec.lo_open else "["
        raise ParameterError(
            name,
            v,
            f"must be finite and in {bracket}{spec.lo:g}, {spec.hi:g}] {spec.unit} ({spec.doc})",
            source,
        )
    return v


def check_fields(obj: Any, specs: Mapping[str, "_Spec"], source: str | None) -> None:
    """Validate and store as float every field of the frozen dataclass ``obj`` named in
    ``specs`` (ParameterError names the field, its value and the allowed range)."""
    for name, spec in specs.items():
        object.__setattr__(obj, name, _check_number(name, getattr(obj, name), spec, source))


def params_from_mapping(
    cls, data: Mapping[str, Any] | None, allowed: Sequence[str], kind: str, source: str | None = None
):
    """``cls(**data, source=source)``, refusing a key not in ``allowed`` with a ParameterError
    that names it and lists the allowed ones (``kind``: e.g. "controller")."""
    data = dict(data or {})
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ParameterError(
            unknown[0], data[unknown[0]], f"unknown {kind} parameter; allowed: {', '.join(allowed)}", source
        )
    return cls(**data, source=source)


def spec(unit: str, doc: str, lo: float, hi: float, lo_open: bool = False) -> "_Spec":
    """A field's unit, meaning and range [lo, hi] (lo excluded when ``lo_open``)."""
    return _Spec(unit, doc, lo, hi, lo_open)


@dataclass(frozen=True)
class VehicleParams:
    """Rocker-bogie geometry, masses, tire and stops (thesis Table 5.2; SI units).

    Geometry at zero joint angles, in the side view of one side (x forward, z up, origin at
    the rocker pivot, which the differential puts on the body centroid, assumption 19):
    rear axle at (-d2, -e), bogie pivot at (d1, 0), front axle at (d1 + a, -e), middle axle at
    (d1 - b, -e). The two sides sit at y = +/- track/2 (assumption 24: lateral offsets
    neglected). ``stop_min``/``stop_max`` bound the bogie joint angle, which equals the
    thesis's theta_L - theta_12 (docs/model.md Sec. 2).

    ``tire_travel`` (m, in (0, r)) is how far the tire compresses before the rim bears; past
    it the contact stiffens by ``rim_stiffness`` (N/m, default 20 k_w). ``None`` (the
    presets) is the thesis's linear tire over its whole radius, which an edge can push in
    without limit (see ``contact.tire_force``).

    ``motor_stall_torque`` (N m) and ``motor_no_load_speed`` (rad/s) are each wheel's drive
    motor (through its gears): the torque it can give falls linearly from the stall torque at
    rest to zero at the no-load speed (a DC motor); braking holds up to the stall torque.
    ``None`` is the thesis's assumption 11, a motor that gives any torque asked of it. The
    thesis gives no motor values: the presets' are assumed (config/vehicles/rocky3.yaml).

    ``mast_height``, ``mast_x`` (m) and ``camera_tilt`` (rad, down) place the mast camera
    (``SENSOR_FIELDS``; the defaults are assumed: the thesis gives only "under 0.5 m").

    ``faults``: ``{"<wheel>.drive": "free" | "locked" | "torque_limit(T)", "<wheel>.steering":
    "stuck(A)", "<bogie>.stop": "broken"}`` (``parse_faults``); stored as sorted pairs.
    """

    a: float
    b: float
    d1: float
    d2: float
    e: float
    track: float
    body_length: float
    body_width: float
    body_height: float
    r: float
    w_t: float
    g: float
    m_B: float
    rho: float
    s: float
    t_s: float
    m_w: float
    k_w: float
    stop_min: float = -1.0
    stop_max: float = 1.0
    tire_travel: float | None = None
    rim_stiffness: float | None = None
    motor_stall_torque: float | None = None
    motor_no_load_speed: float | None = None
    mast_height: float = 0.25
    mast_x: float = 0.08
    camera_tilt: float = 0.35
    steering: str = "six_wheel"
    faults: tuple = ()
    name: str = "custom"
    source: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        src = self.source
        object.__setattr__(self, "faults", parse_faults(self.faults, src))
        for name, spec in (*VEHICLE_FIELDS.items(), *SENSOR_FIELDS.items()):
            object.__setattr__(self, name, _check_number(name, getattr(self, name), spec, src))
        if self.steering not in STEERING_MODES:
            raise ParameterError("steering", self.steering, f"one of {', '.join(STEERING_MODES)}", src)
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError("name", self.name, "a non-empty string", src)
        # Relations between fields (each names the field it constrains).
        if not self.stop_min < self.stop_max:
            raise ParameterError(
                "stop_min", self.stop_min, f"must be below stop_max = {self.stop_max:g} rad", src
            )
        if not 2.0 * self.t_s < self.s:
            raise ParameterError("t_s", self.t_s, f"must be below s/2 = {self.s / 2:g} m (hollow stock)", src)
        if not self.e > self.s / 2:
            raise ParameterError("e", self.e, f"must exceed s/2 = {self.s / 2:g} m (vertical members)", src)
        if not self.a + self.b > 2.0 * self.s:
            raise ParameterError("b", self.b, f"a + b must exceed 2 s = {2 * self.s:g} m (bogie member)", src)
        if not self.d1 + self.d2 > self.s:
            raise ParameterError("d2", self.d2, f"d1 + d2 must exceed s = {self.s:g} m (rocker member)", src)
        if not self.a + self.b > 2.0 * self.r:
            raise ParameterError(
                "b",
                self.b,
                f"a + b must exceed 2 r = {2 * self.r:g} m or the front and middle tires overlap",
                src,
            )
        if not self.d1 - self.b + self.d2 > 2.0 * self.r:
            raise ParameterError(
                "d2",
                self.d2,
                f"d1 - b + d2 (middle to rear axle) must exceed 2 r = {2 * self.r:g} m or the tires overlap",
                src,
            )
        if not self.w_t < self.track:
            raise ParameterError("w_t", self.w_t, f"must be below track = {self.track:g} m", src)
        if self.tire_travel is not None:
            travel = _check_number(
                "tire_travel",
                self.tire_travel,
                _Spec("m", "tire compression before the rim bears", 0.0, 5.0),
                src,
            )
            if not travel < self.r:
                raise ParameterError(
                    "tire_travel",
                    travel,
                    f"must be in (0, r = {self.r:g}) m: tire compression "
                    "before the rim bears (null: no rim, the thesis's linear tire)",
                    src,
                )
            object.__setattr__(self, "tire_travel", travel)
        if self.rim_stiffness is not None:
            object.__setattr__(
                self,
                "rim_stiffness",
                _check_number(
                    "rim_stiffness",
                    self.rim_stiffness,
                    _Spec("N/m", "added stiffness once the rim bears", 0.0, 1.0e9),
                    src,
                ),
            )
        for name, spec in (
            (
                "motor_stall_torque",
                _Spec("N m", "a wheel motor's stall torque (null: unlimited)", 0.0, 1.0e6),
            ),
            (
                "motor_no_load_speed",
                _Spec("rad/s", "a wheel motor's no-load speed (null: unlimited)", 0.0, 1.0e6),
            ),
        ):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _check_number(name, getattr(self, name), spec, src))

    @property
    def rim_k(self) -> float:
        """Stiffness added past ``tire_travel``, N/m (``rim_stiffness``, default 20 k_w)."""
        return 20.0 * self.k_w if self.rim_stiffness is None else self.rim_stiffness

    # -- derived geometry -------------------------------------------------------------
    @property
    def half_track(self) -> float:
        """Lateral offset of each side's wheel plane from the centroid, m."""
        return 0.5 * self.track

    @property
    def nominal_axles_x(self) -> tuple[float, ...]:
        """Axle x positions (m, from the centroid) at zero angles, in WHEEL_NAMES order."""
        f, m, r = self.d1 + self.a, self.d1 - self.b, -self.d2
        return (f, m, r, f, m, r)

    @property
    def ride_height(self) -> float:
        """Height of the body centroid above flat ground at zero angles: r + e, m."""
        return self.r + self.e

    @property
    def min_axle_spacing(self) -> float:
        """Smallest horizontal spacing between two axles on one side, m."""
        return min(self.a + self.b, self.d1 - self.b + self.d2)

    def replace(self, **changes: Any) -> "VehicleParams":
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping in the parameter-file layout (no ``source``)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "source"}
        out["faults"] = dict(self.faults)
        return out

    def drive_faults(self) -> tuple[list[int], list[float]]:
        """Per wheel (WHEEL_NAMES order) the drive fault code and torque limit (N m, inf: none)."""
        codes, limits = [DRIVE_OK] * 6, [math.inf] * 6
        for key, value in self.faults:
            part, _, kind = key.partition(".")
            if kind == "drive":
                codes[WHEEL_NAMES.index(part)], limits[WHEEL_NAMES.index(part)] = drive_fault(value)
        return codes, limits

    def steering_faults(self) -> list[float]:
        """Per wheel the angle its steering is stuck at (rad), NaN where it steers."""
        angles = [math.nan] * 6
        for key, value in self.faults:
            part, _, kind = key.partition(".")
            if kind == "steering":
                angles[WHEEL_NAMES.index(part)] = steering_fault(value)
        return angles

    def wheel_soils(self) -> list[list[float]]:
        """Per wheel the soil forced under it: [mu, Bekker n, k_c, k_phi] (NaN Bekker terms on
        rock), all NaN where the terrain's soil applies."""
        out = [[math.nan] * 4 for _ in range(6)]
        for key, value in self.faults:
            part, _, kind = key.partition(".")
            if kind == "soil":
                soil = SAND if value == "sand" else ROCK
                bek = soil.bekker if soil.bekker is not None else (math.nan,) * 3
                out[WHEEL_NAMES.index(part)] = [soil.mu, *bek]
        return out

    def broken_stops(self) -> list[int]:
        """Per bogie (left, right) 1 where its stop is broken."""
        return [int((f"{b}.stop", "broken") in self.faults) for b in BOGIE_NAMES]


_ALLOWED_KEYS = tuple(f.name for f in dataclasses.fields(VehicleParams) if f.name != "source")


def read_yaml(path: Path) -> Any:
    """Parse a YAML file; every failure becomes a ConfigError naming the file."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror or exc}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"malformed YAML in {path}: {exc}") from None


def vehicle_presets() -> dict[str, Path]:
    """Preset name -> file, from ``config/vehicles``."""
    return presets("vehicles")


def _mapping_from(spec: str | Path, depth: int = 0) -> tuple[dict[str, Any], str]:
    """Resolve a preset name or file into a flat mapping, following ``base`` chains."""
    if depth > 8:
        raise ConfigError(f"vehicle 'base' chain too deep at {spec}")
    named = vehicle_presets()
    path = preset_file(spec, named)
    if path is None:
        raise ConfigError(f"unknown vehicle '{spec}': not a preset ({', '.join(named)}) nor a readable file")
    data = read_yaml(path)
    if isinstance(data, Mapping) and set(data) == {"vehicle"}:
        data = data["vehicle"]
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: a vehicle file holds a mapping of parameters, got {type(data).__name__}")
    data = dict(data)
    base = data.pop("base", None)
    merged: dict[str, Any] = {}
    if base is not None:
        merged, _ = _mapping_from(str(base), depth + 1)
        merged.pop("name", None)
    merged.update(data)
    merged.setdefault("name", path.stem)
    return merged, str(path)


def load_vehicle(
    spec: str | Path | VehicleParams = "rocky3", overrides: Mapping[str, Any] | None = None
) -> VehicleParams:
    """Vehicle parameters from a preset name or a YAML path, with optional field overrides.

    Raises ConfigError for unreadable/malformed files and ParameterError naming the field
    for unknown keys and bad values.
    """
    if isinstance(spec, VehicleParams):
        data, source = spec.to_dict(), spec.source or spec.name
    else:
        data, source = _mapping_from(spec)
    if overrides:
        data.update(overrides)
        source = f"{source} with overrides {', '.join(sorted(overrides))}"
    unknown = sorted(set(data) - set(_ALLOWED_KEYS))
    if unknown:
        raise ParameterError(
            unknown[0],
            data[unknown[0]],
            f"unknown vehicle parameter; allowed: {', '.join(_ALLOWED_KEYS)}",
            source,
        )
    missing = [k for k in VEHICLE_FIELDS if k not in data]
    if missing:
        raise ParameterError(missing[0], None, "missing (give it or name a 'base' preset)", source)
    return VehicleParams(**data, source=source)


CONTROLLER_FIELDS: dict[str, _Spec] = {
    "dt": _Spec("s", "base time step t (thesis 0.05 s)", 0.0, 1.0),
    "speed_min": _Spec(
        "m/s", "lower edge of the forward-speed goal band (thesis 0.05)", 0.0, 5.0, lo_open=False
    ),
    "speed_max": _Spec(
        "m/s", "upper edge of the forward-speed goal band (thesis 0.06)", 0.0, 5.0, lo_open=False
    ),
    "C_a": _Spec("-", "tractive force constant for acceleration", 0.0, 100.0, lo_open=False),
    "C_d": _Spec("-", "tractive force constant for deceleration", 0.0, 100.0, lo_open=False),
    "C_p": _Spec("-", "share of the tractive force taken by the two rear wheels", 0.0, 1.0, lo_open=False),
    "d_p": _Spec("N m s/rad", "damping on each rocker pivot", 0.0, 10.0, lo_open=False),
    "startup_accel": _Spec(
        "m/s^2", "acceleration of the first second, Eq. 3.12 (0.05)", 0.0, 10.0, lo_open=False
    ),
    "startup_time": _Spec("s", "duration of the start-up acceleration (1 s)", 0.0, 60.0, lo_open=False),
    "lateral_friction_ratio": _Spec(
        "-", "lateral over tangential friction limit (assumption 21: 0.75)", 0.0, 1.0
    ),
    "dt_knee_speed": _Spec("m/s", "speed above which the time step shrinks (0.07)", 0.0, 10.0),
    "dt_min_fraction": _Spec("-", "smallest time step as a fraction of dt (0.1)", 0.0, 1.0),
    "stall_time": _Spec("s", "time without forward progress that counts as a stall", 0.0, 1.0e4),
    "stall_distance": _Spec("m", "progress needed within stall_time", 0.0, 10.0),
    "arrive_radius": _Spec(
        "m",
        "wheel one within this of the destination = arrived (0.1; 0: a destination never ends the run)",
        0.0,
        10.0,
        lo_open=False,
    ),
    "max_time": _Spec("s", "simulated time limit of a run", 0.0, 1.0e6),
    "max_steer": _Spec("rad", "largest steering angle of wheel one", 0.0, 1.5),
    "joint_tolerance": _Spec(
        "N m", "hinge and roll moment tolerance of the quasi-static adjustment", 0.0, 1.0
    ),
    "tip_roll": _Spec("rad", "roll beyond which the rover counts as tipped over", 0.0, 1.5707),
    "tip_pitch": _Spec("rad", "pitch beyond which the rover counts as tipped over", 0.0, 1.5707),
    "max_joint_rate": _Spec("rad/s", "fastest a joint or the roll may move while settling", 0.0, 1.0e3),
    "tip_time": _Spec(
        "s",
        "time with the centre of gravity outside the support polygon that counts as tipped over",
        0.0,
        60.0,
    ),
}


#: Traction laws: the thesis's C_p split with its braking rules (Sec. 3.1), or the allocation
#: that minimises the largest ratio of tractive to normal force (``traction.py``).
TRACTION_LAWS = ("thesis", "optimal")


@dataclass(frozen=True)
class ControllerParams:
    """Traction control, time stepping and run limits of the quasi-static simulator (SI units).

    Thesis Sec. 3.1 (Eq. 3.12-3.15), Table 5.2 and docs/model.md Sec. 8 and 20. The speed band
    [speed_min, speed_max] is the forward-speed goal; commands may move it.
    """

    dt: float = 0.05
    speed_min: float = 0.05
    speed_max: float = 0.06
    C_a: float = 1.0
    C_d: float = 1.0
    C_p: float = 0.5
    d_p: float = 0.001
    startup_accel: float = 0.05
    startup_time: float = 1.0
    lateral_friction_ratio: float = 0.75
    dt_knee_speed: float = 0.07
    dt_min_fraction: float = 0.1
    stall_time: float = 10.0
    stall_distance: float = 0.01
    arrive_radius: float = 0.1
    max_time: float = 600.0
    max_steer: float = 1.2
    joint_tolerance: float = 0.01
    tip_roll: float = 1.0
    tip_pitch: float = 1.2
    tip_time: float = 0.5
    max_joint_rate: float = 2.0
    traction_law: str = "optimal"
    source: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        check_fields(self, CONTROLLER_FIELDS, self.source)
        if self.traction_law not in TRACTION_LAWS:
            raise ParameterError(
                "traction_law", self.traction_law, f"one of {', '.join(TRACTION_LAWS)}", self.source
            )
        if not self.speed_min <= self.speed_max:
            raise ParameterError(
                "speed_min",
                self.speed_min,
                f"must not exceed speed_max = {self.speed_max:g} m/s",
                self.source,
            )

    def replace(self, **changes: Any) -> "ControllerParams":
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, source: str | None = None) -> "ControllerParams":
        return params_from_mapping(cls, data, (*CONTROLLER_FIELDS, "traction_law"), "controller", source)
