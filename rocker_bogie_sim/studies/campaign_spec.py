"""A mission campaign's spec (``load_spec``: every field checked), the missions drawn from it
(``mission``: each deterministic given its seed) and each mission built into the arguments of
``model.mission.run_mission`` (``_build``); ``studies.campaign`` runs them.

The spec (YAML, SI units: m, rad, s; docs/campaigns.md has the whole list)::

    name: mars_like
    missions: 200
    seed: 1
    terrain: {kind: random, L: 16.0, U: 0.1, P_max: [0.03, 0.07], rock_fraction: [0.2, 0.5]}
    start: {x: 1.5, y: 1.5, yaw: toward_goal}
    goal: {distance: 10.0, heading: [0.35, 1.22], margin: 1.0}
    vehicle: rocky3
    vehicle_overrides: {}
    faults: {choice: ["", "middle_left.drive=locked"]}
    planner: {horizon: 2.0}
    autonomy: {}
    lookahead: {}
    controller: {}
    control_rate: 10.0
    max_time: 600.0

A value is drawn per mission where it is written ``{uniform: [lo, hi]}`` or ``{choice: [a, b,
...]}``; the terrain's and the goal's numbers also take ``[lo, hi]`` for a uniform range.
Mission i's draws come from its own generator (numpy SeedSequence of (seed, i)), so mission i
is the same mission whatever N is, whatever runs it and in whatever order.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from ..errors import ConfigError, ParameterError, RockerBogieError

__all__ = [
    "CampaignSpec",
    "load_spec",
    "mission",
    "missions",
    "SETTINGS",
    "RANDOM_TERRAIN",
    "PERCEPTION",
]

#: Spec sections holding parameter overrides (each a mapping of field: value or draw).
SETTINGS = ("vehicle_overrides", "planner", "autonomy", "lookahead", "controller", "lookahead_controller")
#: Random-terrain fields (model.terrain.random_terrain, Eq. 2.1) and their defaults.
RANDOM_TERRAIN = {"L": 16.0, "U": 0.1, "P_max": 0.05, "rock_fraction": 1.0 / 3.0, "border_height": 1.0,
                  "flat_corner": 3.0}  # fmt: skip
#: Every top-level field of a spec.
_TOP = {
    "name",
    "missions",
    "seed",
    "terrain",
    "start",
    "goal",
    "vehicle",
    "faults",
    "control_rate",
    "max_time",
    "perception",
    *SETTINGS,
}
#: The ``perception`` section: what the planner knows of the terrain (``run_mission``).
PERCEPTION = {"terrain_source": "truth", "sensor_noise": True, "camera_rate": 2.0, "camera": {}}


# -- the spec ----------------------------------------------------------------------------------


def _draw_form(path: str, value: Any, numeric_range: bool) -> tuple[str, Any] | None:
    """('uniform', (lo, hi)) or ('choice', [...]) when ``value`` is a draw, else None."""
    if isinstance(value, Mapping) and len(value) == 1 and next(iter(value)) in ("uniform", "choice"):
        kind, arg = next(iter(value.items()))
    elif numeric_range and isinstance(value, (list, tuple)):
        kind, arg = "uniform", value
    else:
        return None
    if kind == "uniform":
        if (
            not isinstance(arg, (list, tuple))
            or len(arg) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in arg)
            or not all(math.isfinite(float(v)) for v in arg)
            or float(arg[0]) > float(arg[1])
        ):
            raise ParameterError(path, value, "a uniform draw is [lo, hi], two finite numbers with lo <= hi")
        return "uniform", (float(arg[0]), float(arg[1]))
    if not isinstance(arg, (list, tuple)) or not arg:
        raise ParameterError(path, value, "a choice is a non-empty list of values")
    return "choice", list(arg)


def _walk_draws(section: Any, path: str, numeric_range: bool, out: list) -> None:
    if not isinstance(section, Mapping):
        return
    for k in sorted(section):
        p = f"{path}.{k}"
        form = _draw_form(p, section[k], numeric_range)
        if form is not None:
            out.append((p, form))


@dataclasses.dataclass(frozen=True)
class CampaignSpec:
    """A campaign's spec, checked (``load_spec``): ``raw`` the normalized mapping, ``digest``
    its hash without ``missions`` (so a campaign can be extended), ``draws`` the fields drawn
    per mission, in the order they are drawn."""

    raw: Mapping[str, Any]
    digest: str
    draws: tuple[tuple[str, tuple[str, Any]], ...]

    @property
    def name(self) -> str:
        return str(self.raw["name"])

    @property
    def count(self) -> int:
        return int(self.raw["missions"])


def _number(path: str, v: Any, lo: float, hi: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise ParameterError(path, v, f"a finite number in [{lo:g}, {hi:g}]")
    if not lo <= float(v) <= hi:
        raise ParameterError(path, v, f"must be in [{lo:g}, {hi:g}]")
    return float(v)


def _read_spec(spec: str | Path | Mapping[str, Any]) -> dict[str, Any]:
    """The spec's fields as a new mapping, from a mapping or read from a YAML file (ConfigError
    for an unreadable or malformed file, or one that is not a mapping)."""
    if isinstance(spec, Mapping):
        return dict(spec)
    from ..model.params import read_yaml

    raw = read_yaml(Path(spec))
    if not isinstance(raw, Mapping):
        raise ConfigError(f"campaign spec {spec}: a mapping of fields, got {type(raw).__name__}")
    return dict(raw)


def _check_top(raw: dict[str, Any], count: int | None) -> None:
    """Check the top-level fields of ``raw`` and fill in their defaults, in place: no unknown
    field, ``count`` (if given) as the number of missions, the settings sections mappings, the
    numbers in range, the ``perception`` section complete."""
    unknown = sorted(set(raw) - _TOP)
    if unknown:
        raise ParameterError(
            unknown[0], raw[unknown[0]], f"unknown campaign field; allowed: {', '.join(sorted(_TOP))}"
        )
    if count is not None:
        raw["missions"] = count
    raw.setdefault("name", "campaign")
    raw.setdefault("missions", 100)
    raw.setdefault("seed", 0)
    raw.setdefault("vehicle", "rocky3")
    raw.setdefault("faults", "")
    raw.setdefault("control_rate", 10.0)
    raw.setdefault("max_time", 600.0)
    for key in SETTINGS:
        raw.setdefault(key, {})
        if not isinstance(raw[key], Mapping):
            raise ParameterError(key, raw[key], "a mapping of parameter: value")
        raw[key] = dict(raw[key])
    n = raw["missions"]
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 10_000_000:
        raise ParameterError("missions", n, "a whole number in [1, 10000000]")
    if isinstance(raw["seed"], bool) or not isinstance(raw["seed"], int) or raw["seed"] < 0:
        raise ParameterError("seed", raw["seed"], "a whole number >= 0")
    _number("control_rate", raw["control_rate"], 0.1, 1000.0)
    raw["perception"] = _perception(raw.get("perception") or {})
    _number("max_time", raw["max_time"], 1.0, 1.0e6)


def _perception(perception: Any) -> dict[str, Any]:
    """The ``perception`` section with its defaults (``PERCEPTION``) filled in; its values are
    checked when a mission is built (``_build``)."""
    if not isinstance(perception, Mapping):
        raise ParameterError("perception", perception, f"a mapping of {', '.join(PERCEPTION)}")
    bad = sorted(set(perception) - set(PERCEPTION))
    if bad:
        raise ParameterError(
            f"perception.{bad[0]}", perception[bad[0]], f"perception fields: {', '.join(PERCEPTION)}"
        )
    return {**PERCEPTION, **perception}


def _check_terrain(raw: dict[str, Any]) -> str:
    """Check the ``terrain`` section of ``raw`` (a name alone: a preset) and fill in its
    defaults, in place; returns its kind (random, preset or file)."""
    terrain = raw.get("terrain", {"kind": "random"})
    if isinstance(terrain, str):
        terrain = {"kind": "preset", "name": terrain}
    if not isinstance(terrain, Mapping):
        raise ParameterError("terrain", terrain, "a mapping with kind: random | preset | file")
    terrain = dict(terrain)
    kind = terrain.setdefault("kind", "random")
    if kind == "random":
        bad = sorted(set(terrain) - {"kind", *RANDOM_TERRAIN})
        if bad:
            raise ParameterError(
                f"terrain.{bad[0]}", terrain[bad[0]], f"random terrain fields: {', '.join(RANDOM_TERRAIN)}"
            )
        for k, v in RANDOM_TERRAIN.items():
            terrain.setdefault(k, v)
    elif kind in ("preset", "file"):
        if "name" not in terrain:
            raise ParameterError(
                "terrain.name", None, f"a {kind} terrain needs its name (preset name or file path)"
            )
        bad = sorted(set(terrain) - {"kind", "name"})
        if bad:
            raise ParameterError(f"terrain.{bad[0]}", terrain[bad[0]], f"a {kind} terrain has kind and name")
    else:
        raise ParameterError("terrain.kind", kind, "one of random, preset, file")
    raw["terrain"] = terrain
    return kind


def _check_start_goal(raw: dict[str, Any], kind: str) -> None:
    """Check the ``start`` and ``goal`` sections of ``raw`` and fill in their defaults, in
    place (on a random terrain of ``kind``: the start in the flat corner, a goal 10 m away)."""
    start = raw.get("start", {})
    goal = raw.get("goal", {})
    if not isinstance(start, Mapping):
        raise ParameterError("start", start, "a mapping with x, y (m) and yaw (rad or 'toward_goal')")
    if not isinstance(goal, Mapping):
        raise ParameterError("goal", goal, "a mapping: x, y (m), or distance (m) and heading (rad)")
    start, goal = dict(start), dict(goal)
    bad = sorted(set(start) - {"x", "y", "yaw"})
    if bad:
        raise ParameterError(f"start.{bad[0]}", start[bad[0]], "start fields: x, y, yaw")
    bad = sorted(set(goal) - {"x", "y", "distance", "heading", "margin"})
    if bad:
        raise ParameterError(
            f"goal.{bad[0]}", goal[bad[0]], "goal fields: x, y, or distance, heading; margin"
        )
    if kind == "random":
        start.setdefault("x", 1.5)  # the middle of the default 3 m flat corner
        start.setdefault("y", 1.5)
        if "x" not in goal and "distance" not in goal:
            goal.update(distance=10.0, heading=[0.35, 1.22])
    start.setdefault("yaw", "toward_goal")
    if (
        ("x" in goal) != ("y" in goal)
        or ("distance" in goal) != ("heading" in goal)
        or ("x" in goal and "distance" in goal)
    ):
        raise ParameterError("goal", goal, "give x and y (m), or distance (m) and heading (rad), not both")
    goal.setdefault("margin", 1.0)
    raw["start"], raw["goal"] = start, goal


def _spec_draws(raw: Mapping[str, Any], kind: str) -> list[tuple[str, tuple[str, Any]]]:
    """The fields of the checked spec ``raw`` drawn per mission, (path, form), in the order
    they are drawn; checks ``faults`` (a fault text or a draw)."""
    draws: list = []
    _walk_draws(raw["terrain"], "terrain", kind == "random", draws)
    _walk_draws(raw["start"], "start", True, draws)
    _walk_draws(raw["goal"], "goal", True, draws)
    faults = raw["faults"]
    form = _draw_form("faults", faults, False)
    if form is not None:
        draws.append(("faults", form))
    elif not isinstance(faults, str):
        raise ParameterError(
            "faults", faults, "a fault text ('<wheel>.drive=locked,...'; '' none) or {choice: [...]}"
        )
    for key in SETTINGS:
        _walk_draws(raw[key], key, False, draws)
    _walk_draws(raw["perception"], "perception", False, draws)
    return draws


def load_spec(spec: str | Path | Mapping[str, Any], count: int | None = None) -> CampaignSpec:
    """The campaign spec from a YAML file or a mapping, every field checked (ParameterError
    names the field and what is allowed; ConfigError for an unreadable or malformed file);
    ``count`` overrides its number of missions."""
    raw = _read_spec(spec)
    _check_top(raw, count)
    kind = _check_terrain(raw)
    _check_start_goal(raw, kind)
    draws = _spec_draws(raw, kind)
    body = {k: v for k, v in raw.items() if k != "missions"}
    digest = hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()[:16]
    cs = CampaignSpec(raw, digest, tuple(draws))
    # every mission's setting must build: check the first (and any drawn choice) now
    for m in missions(cs, range(min(cs.count, 4))):
        _check_mission(m)
    return cs


# -- the missions ------------------------------------------------------------------------------


def _set(mission: dict, path: str, value: Any) -> None:
    parts = path.split(".")
    d = mission
    for p in parts[:-1]:
        d = d[p]
    d[parts[-1]] = value


def _mission_rng(seed: int, i: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(i,)))


def mission(spec: CampaignSpec, i: int) -> dict[str, Any]:
    """Mission ``i`` of the campaign, every draw made: terrain (with its seed), start, goal,
    vehicle, overrides, faults, settings (a JSON-able mapping; ``run_one`` runs it)."""
    raw = spec.raw
    rng = _mission_rng(int(raw["seed"]), i)
    m = json.loads(
        json.dumps(
            {k: raw[k] for k in ("terrain", "start", "goal", "vehicle", "faults", "perception", *SETTINGS)}
        )
    )
    for path, (kind, arg) in spec.draws:
        if kind == "uniform":
            value = float(rng.uniform(arg[0], arg[1]))
        else:
            value = arg[int(rng.integers(len(arg)))]
        _set(m, path, value)
    terrain_seed = int(rng.integers(0, 2**31 - 1))
    if m["terrain"]["kind"] == "random":
        m["terrain"]["seed"] = terrain_seed
    sensor_seed = int(rng.integers(0, 2**31 - 1))  # drawn after the terrain's: it keeps its seed
    if m["perception"]["terrain_source"] == "sensed":
        m["perception"]["sensor_seed"] = sensor_seed
    goal, start = m["goal"], m["start"]
    if "distance" in goal:
        if "x" not in start:
            raise ParameterError(
                "goal.distance", goal["distance"], "a goal by distance needs start.x and start.y"
            )
        sx, sy = float(start["x"]), float(start["y"])
        d, h = float(goal["distance"]), float(goal["heading"])
        goal = {
            "x": sx + d * math.cos(h),
            "y": sy + d * math.sin(h),
            "distance": d,
            "heading": h,
            "margin": goal["margin"],
        }
        m["goal"] = goal
    if start.get("yaw") == "toward_goal" and "x" in start and "x" in goal:
        start["yaw"] = math.atan2(goal["y"] - float(start["y"]), goal["x"] - float(start["x"]))
    return {
        "mission": i,
        "campaign": spec.digest,
        **m,
        "control_rate": float(raw["control_rate"]),
        "max_time": float(raw["max_time"]),
    }


def missions(spec: CampaignSpec, which: Iterable[int] | None = None) -> list[dict[str, Any]]:
    return [mission(spec, i) for i in (range(spec.count) if which is None else which)]


# -- a mission built ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=16)
def _vehicle(name: str, overrides_json: str):
    from ..model.params import load_vehicle

    return load_vehicle(name, json.loads(overrides_json) or None)


@functools.lru_cache(maxsize=4)
def _named_terrain(name: str):
    """A preset or a terrain file (load_terrain), loaded once a process."""
    from ..model.terrain import load_terrain

    return load_terrain(name)


def _terrain(t: Mapping[str, Any]):
    from ..model.terrain import random_terrain

    if t["kind"] != "random":
        return _named_terrain(str(t["name"]))
    return random_terrain(
        float(t["L"]),
        float(t["U"]),
        float(t["P_max"]),
        int(t["seed"]),
        rock_fraction=float(t["rock_fraction"]),
        border_height=float(t["border_height"]),
        flat_corner=float(t["flat_corner"]),
        name=f"random_{t['seed']}",
    )


def _build(m: Mapping[str, Any]):
    """(vehicle, terrain, start, goal, settings) of mission ``m``, each checked."""
    from ..model.autonomy import AutonomyParams
    from ..model.lookahead import LookaheadParams
    from ..model.params import ControllerParams
    from ..model.planner import PlannerParams

    over = dict(m["vehicle_overrides"])
    if m["faults"]:
        over["faults"] = m["faults"]
    vehicle = _vehicle(str(m["vehicle"]), json.dumps(over, sort_keys=True))
    terrain = _terrain(m["terrain"])
    st = m["start"]
    if "x" not in st and m["terrain"]["kind"] != "random":
        sc = terrain.scenario.get("start") or {}
        st = {"x": sc.get("x"), "y": sc.get("y"), "yaw": sc.get("yaw", 0.0)}
    goal = m["goal"]
    if "x" not in goal:
        sc = terrain.scenario.get("goal") or {}
        goal = {"x": sc.get("x"), "y": sc.get("y"), "margin": goal.get("margin", 1.0)}
    for what, p in (("start", st), ("goal", goal)):
        if p.get("x") is None or p.get("y") is None:
            raise ParameterError(what, p, f"terrain '{terrain.name}' names no {what}: give x and y")
    x0, x1, y0, y1 = terrain.bounds
    margin = float(goal.get("margin", 1.0))
    gx, gy = float(goal["x"]), float(goal["y"])
    if not (x0 + margin <= gx <= x1 - margin and y0 + margin <= gy <= y1 - margin):
        raise ParameterError(
            "goal",
            (round(gx, 3), round(gy, 3)),
            f"mission {m['mission']}: the goal must be at least {margin:g} m inside the map "
            f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m (a larger terrain.L, or a shorter goal.distance)",
        )
    yaw = st.get("yaw", 0.0)
    if yaw == "toward_goal":
        yaw = math.atan2(gy - float(st["y"]), gx - float(st["x"]))
    per = m.get("perception") or PERCEPTION
    if per["terrain_source"] not in ("truth", "sensed"):
        raise ParameterError("perception.terrain_source", per["terrain_source"], "one of truth, sensed")
    if not isinstance(per["sensor_noise"], bool):
        raise ParameterError("perception.sensor_noise", per["sensor_noise"], "true or false")
    _number("perception.camera_rate", per["camera_rate"], 0.1, 100.0)
    if not isinstance(per["camera"], Mapping):
        raise ParameterError("perception.camera", per["camera"], "a mapping of CameraParams fields")
    sensed = {}
    if per["terrain_source"] == "sensed":
        from ..sensors import CameraParams

        try:
            camera = CameraParams(**per["camera"])
        except TypeError as exc:
            raise ParameterError("perception.camera", per["camera"], f"CameraParams fields: {exc}") from None
        sensed = dict(
            terrain_source="sensed",
            camera=camera,
            camera_rate=float(per["camera_rate"]),
            sensor_noise=per["sensor_noise"],
            sensor_seed=int(per.get("sensor_seed", 0)),
        )
    settings = dict(
        **sensed,
        planner=PlannerParams.from_mapping(m["planner"], "campaign planner"),
        params=AutonomyParams.from_mapping(m["autonomy"], "campaign autonomy"),
        lookahead=LookaheadParams.from_mapping(m["lookahead"], "campaign lookahead")
        if m["lookahead"]
        else None,
        controller=ControllerParams.from_mapping(m["controller"], "campaign controller"),
        # the look-ahead's rovers: the rover's controller with these changes (run_mission's own
        # rule for it: no arrive radius, the mission's time limit); none: the rover's
        lookahead_controller=ControllerParams.from_mapping(
            {**m["controller"], **m["lookahead_controller"]}, "campaign lookahead_controller"
        ).replace(arrive_radius=0.0, max_time=float(m["max_time"]))
        if m.get("lookahead_controller")
        else None,
    )
    return vehicle, terrain, (float(st["x"]), float(st["y"]), float(yaw)), (gx, gy), settings


def _check_mission(m: Mapping[str, Any]) -> None:
    try:
        _build(m)
    except ParameterError:
        raise
    except RockerBogieError as exc:
        raise ParameterError("terrain", m["terrain"], str(exc)) from None
