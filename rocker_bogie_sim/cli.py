"""Offline command line: ``rocker_bogie place ...``, ``drive``, ``study``, ``bag``, ``urdf`` and more.

Errors go to stderr with exit status 2; results to stdout (``--json`` for one JSON object).
The argument parser: ``cli_parser.build_parser``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .cli_parser import build_parser
from .errors import RockerBogieError
from .model.kinematics import body_quaternion, body_rpy
from .model.mass import mass_properties
from .model.params import WHEEL_NAMES, load_vehicle, vehicle_presets
from .model.placement import steer_and_place
from .model.steering import yaw_rate_from_radius, yaw_rate_from_wheel_one
from .model.terrain import load_terrain, terrain_presets
from .model.views import static_contact_forces

__all__ = ["main", "placement_report"]


def finite_json(obj: Any) -> Any:
    """``obj`` with every NaN or infinite number as None (JSON null), numpy values as Python
    ones: NaN and Infinity are not JSON, and a reader (jq, JSON.parse) refuses them."""
    if isinstance(obj, dict):
        return {str(k): finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return finite_json(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def json_text(obj: Any) -> str:
    """Strict JSON (never NaN/Infinity: those become null), indented."""
    return json.dumps(finite_json(obj), indent=2, allow_nan=False)


def _parse_sets(items: Sequence[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise RockerBogieError(f"--set expects key=value, got {item!r}")
        try:
            out[key.strip()] = float(value)
        except ValueError:
            out[key.strip()] = value.strip()
    return out


def _vehicle_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """``--set`` values and ``--fault`` entries as load_vehicle overrides."""
    sets = _parse_sets(getattr(args, "set", []))
    if getattr(args, "fault", None):
        sets["faults"] = list(args.fault)
    return sets


def _vec(v: np.ndarray) -> list[float]:
    return [round(float(a), 9) for a in np.asarray(v).ravel()]


def _scenario(args: argparse.Namespace):
    """Vehicle, terrain and start pose (x, y, yaw) from the arguments, the pose defaulting to
    the terrain file's ``start``."""
    vehicle = load_vehicle(args.vehicle, _vehicle_overrides(args))
    terrain = load_terrain(args.terrain, height=args.height, soil=args.soil)
    start = dict(terrain.scenario.get("start", {}))
    x = args.x if args.x is not None else start.get("x")
    y = args.y if args.y is not None else start.get("y")
    yaw = args.yaw if args.yaw is not None else start.get("yaw", 0.0)
    return vehicle, terrain, x, y, yaw


def placement_report(args: argparse.Namespace) -> dict[str, Any]:
    vehicle, terrain, x, y, yaw = _scenario(args)
    if x is None or y is None:
        raise RockerBogieError(f"terrain '{terrain.name}' names no start pose: give --x and --y")
    for name, v in (("x", x), ("y", y), ("yaw", yaw), ("speed", args.speed)):
        if not math.isfinite(float(v)):
            raise RockerBogieError(f"--{name} = {v!r}: must be a finite number")
    speed = float(args.speed)
    mass = mass_properties(vehicle)
    if args.yaw_rate is not None:
        yaw_rate = float(args.yaw_rate)
    elif args.radius is not None:
        yaw_rate = float(yaw_rate_from_radius(args.radius, speed))
    elif args.steer is not None:
        wheel_one = (vehicle.nominal_axles_x[0], vehicle.half_track)
        from .model.steering import ackerman_pivot_x

        yaw_rate = float(yaw_rate_from_wheel_one(args.steer, speed, wheel_one, ackerman_pivot_x(vehicle)))
    else:
        yaw_rate = 0.0
    res, steer = steer_and_place(
        vehicle, terrain, float(x), float(y), float(yaw), speed=speed, yaw_rate=yaw_rate, mass=mass
    )
    forces = static_contact_forces(res.kinematics, mass, vehicle.g)
    cfg = res.config
    roll, pitch, yaw_b = body_rpy(cfg)
    soils = terrain.soil_at(res.contact.point[..., 0], res.contact.point[..., 1])
    wheels = {}
    for i, name in enumerate(WHEEL_NAMES):
        wheels[name] = {
            "contact_point": _vec(res.contact.point[i]),
            "contact_angle": round(float(res.contact.angle[i]), 9),
            "normal_force": round(float(forces.normal_force[i]), 9),
            "vertical_load": round(float(forces.vertical_load[i]), 9),
            "tractive_force": round(float(forces.tractive_force[i]), 9),
            "lateral_force": round(float(forces.lateral_force[i]), 9),
            "wheel_centre": _vec(res.kinematics.wheel_centres[i]),
            "steering_angle": round(float(cfg.steering[i]), 9),
            "spin_rate": round(float(steer.spin_rates[i]), 9),
            "soil": terrain.soil_name(int(soils[i])),
        }
    return {
        "vehicle": vehicle.name,
        "terrain": terrain.name,
        "frame": "REP-103 world: x forward, y left, z up; SI units (m, rad, N, kg)",
        "body": {
            "x": float(cfg.x),
            "y": float(cfg.y),
            "z": round(float(cfg.z), 9),
            "roll": round(float(roll), 9),
            "pitch": round(float(pitch), 9),
            "yaw": round(float(yaw_b), 9),
            "quaternion_xyzw": _vec(body_quaternion(cfg)),
        },
        "joints": {
            "rocker_left": round(float(cfg.rocker), 9),
            "rocker_right": round(float(-cfg.rocker), 9),
            "bogie_left": round(float(cfg.bogie_left), 9),
            "bogie_right": round(float(cfg.bogie_right), 9),
        },
        "command": {
            "speed": speed,
            "yaw_rate": yaw_rate,
            "lateral_acceleration": round(float(steer.lateral_acceleration), 9),
        },
        "wheels": wheels,
        "total_mass": round(mass.total, 9),
        "weight": round(forces.weight, 9),
        "sum_vertical_load": round(float(forces.vertical_load.sum()), 9),
        "statically_stable": bool(forces.stable),
        "solver": {"iterations": res.iterations, "max_clearance_error_m": float(res.residual)},
    }


def _print_placement(rep: dict[str, Any]) -> None:
    b, j = rep["body"], rep["joints"]
    print(
        f"{rep['vehicle']} on {rep['terrain']}  "
        f"(mass {rep['total_mass']:.3f} kg, weight {rep['weight']:.3f} N)"
    )
    print(
        f"body  x {b['x']:.4f}  y {b['y']:.4f}  z {b['z']:.4f} m   roll {math.degrees(b['roll']) + 0.0:.3f}  "
        f"pitch {math.degrees(b['pitch']) + 0.0:.3f}  yaw {math.degrees(b['yaw']):.3f} deg"
    )
    print("joints " + "  ".join(f"{k} {math.degrees(v):.3f} deg" for k, v in j.items()))
    print(
        f"{'wheel':14s} {'contact x':>9s} {'y':>8s} {'z':>8s} "
        f"{'angle':>8s} {'normal N':>9s} {'steer':>7s} soil"
    )
    for name, w in rep["wheels"].items():
        cx, cy, cz = w["contact_point"]
        print(
            f"{name:14s} {cx:9.4f} {cy:8.4f} {cz:8.4f} {math.degrees(w['contact_angle']):7.2f}° "
            f"{w['normal_force']:9.4f} {math.degrees(w['steering_angle']):6.2f}° {w['soil']}"
        )
    print(
        f"sum of vertical loads {rep['sum_vertical_load']:.4f} N; "
        f"statically stable: {rep['statically_stable']}"
    )


class _Progress:
    """A one-line progress bar on stderr (only when stderr is a terminal, or when forced)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.last = -1

    def __call__(self, fraction: float) -> None:
        if not self.enabled:
            return
        pct = int(100 * min(max(fraction, 0.0), 1.0))
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            sys.stderr.write(f"\r[{bar:<25s}] {pct:3d}% of the time limit")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.last >= 0:
            sys.stderr.write("\n")


def drive_report(args: argparse.Namespace) -> dict[str, Any]:
    from . import output
    from .model.params import ControllerParams
    from .model.simulator import Simulator

    vehicle, terrain, x, y, yaw = _scenario(args)
    goal = (
        args.goal
        if args.goal is not None
        else (
            [terrain.scenario["goal"]["x"], terrain.scenario["goal"]["y"]]
            if "goal" in terrain.scenario
            else None
        )
    )
    if x is None or y is None or goal is None:
        raise RockerBogieError(
            f"terrain '{terrain.name}' names no start pose or goal: give --x, --y and --goal"
        )
    ctrl_kw = {"max_time": args.max_time, "traction_law": args.traction}
    if args.dt is not None:
        ctrl_kw["dt"] = args.dt
    if args.speed is not None:
        ctrl_kw["speed_min"] = args.speed
        ctrl_kw["speed_max"] = args.speed + 0.01
    ctrl = ControllerParams(**ctrl_kw)
    sim = Simulator(vehicle, terrain, ctrl, batch=1)
    status = sim.reset(float(x), float(y), float(yaw), goal=goal)
    if status[0] != 0:
        raise RockerBogieError(
            f"the rover cannot be placed at the start (x={x}, y={y}, yaw={yaw}): "
            f"{'off the map' if status[0] == 5 else 'beyond the mechanical stops'}"
        )
    progress = _Progress(args.progress or sys.stderr.isatty())
    try:
        records = sim.run(progress=progress)
    finally:
        progress.close()
    summary = sim.summary()[0]
    summary = {
        "vehicle": vehicle.name,
        "terrain": terrain.name,
        "start": [float(x), float(y), float(yaw)],
        "goal": [float(goal[0]), float(goal[1])],
        **summary,
        "units": "SI (m, s, J, rad, N)",
    }
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        rec = output.rover_slice(records)
        files = {
            "csv": str(output.write_csv(out / "run.csv", rec)),
            "npz": str(output.write_npz(out / "run.npz", records, summary)),
        }
        if args.plot:
            files["side_profile"] = str(
                output.plot_side_profile(
                    out / "side_profile.png",
                    vehicle,
                    terrain,
                    rec,
                    title=f"{vehicle.name} on {terrain.name}: {summary['outcome']}",
                )
            )
            files["time_series"] = str(
                output.plot_time_series(
                    out / "time_series.png", rec, title=f"{vehicle.name} on {terrain.name}"
                )
            )
        (out / "summary.json").write_text(json_text(summary))
        summary["files"] = files
    elif args.plot:
        raise RockerBogieError("--plot needs --out DIR to write the PNG files into")
    return summary


def study_report(args: argparse.Namespace) -> dict[str, Any]:
    from .studies import report, runner as S
    from .studies.trials import SearchSpec

    spec = SearchSpec(args.start, args.stop, args.step, args.resolution)
    out = Path(args.out) if args.out else None
    with S.Runner(
        jobs=args.jobs, scheduler=args.scheduler, progress=args.progress or sys.stderr.isatty()
    ) as runner:
        # what every study takes: the search, the run's limits and rules, where trials run
        run = dict(
            spec=spec,
            max_time=args.max_time,
            traction_law=args.traction,
            allow_interference=args.allow_interference,
            runner=runner,
        )
        if args.study_command == "compare":
            rep = S.compare(args.vehicles, terrains=args.terrains, soils=args.soils, **run)
            if out:
                rep["files"] = report.write_compare(rep, out)
            return rep
        where = dict(vehicle=args.vehicle, terrain=args.terrain, soil=args.soil)
        if args.study_command == "sweep":
            rows = S.sweep(args.study, args.grid, hold_yaw=args.hold_yaw, **where, **run)
            rep = {"study": args.study, "rows": rows}
            if out:
                rep["files"] = report.write_sweep(rows, out, args.study)
            return rep
        if args.study_command == "fault":
            rep = S.fault_study(args.study, faults=args.faults, **where, **run)
            if out:
                out.mkdir(parents=True, exist_ok=True)
                (out / "fault.json").write_text(json_text(rep))
                rep["files"] = {"json": str(out / "fault.json")}
            return rep
        rep = S.climb_like(
            args.study_command,
            gravity=args.gravity,
            stops=args.stops,
            track=getattr(args, "track", None),
            sets=_vehicle_overrides(args),
            vary=getattr(args, "vary", "depth"),
            depth=getattr(args, "depth", None),
            hold_yaw=getattr(args, "hold_yaw", False),
            **where,
            **run,
        )
        if out:
            out.mkdir(parents=True, exist_ok=True)
            (out / f"{args.study_command}.json").write_text(json_text(rep))
            rep["files"] = {
                "json": str(out / f"{args.study_command}.json"),
                "plot": str(report.plot_search(rep, out / f"{args.study_command}.png")),
            }
        return rep


def campaign_report(args: argparse.Namespace) -> dict[str, Any]:
    from .studies import campaign as C

    if args.campaign_command == "run":
        if args.jobs is not None and args.jobs < 1:
            raise RockerBogieError(f"--jobs = {args.jobs}: allowed a whole number >= 1")
        spec = C.load_spec(args.spec, args.missions)
        rep = C.run_campaign(
            spec,
            args.out,
            jobs=args.jobs,
            scheduler=args.scheduler,
            progress=args.progress or sys.stderr.isatty(),
        )
        rows = C.read_rows(args.out / "missions.jsonl", spec.digest)
        rows = [r for r in rows if r["mission"] < spec.count]
        rep["report"] = C.report(rows)
        rep["files"] = C.write_report(rows, args.out)
        return rep
    if args.campaign_command == "report":
        rows = _campaign_rows(args.dir)
        return {"report": C.report(rows), "files": C.write_report(rows, args.dir)}
    if not (0.0 < args.alpha < 1.0):
        raise RockerBogieError(f"--alpha = {args.alpha}: allowed (0, 1)")
    return C.compare(_campaign_rows(args.a), _campaign_rows(args.b), alpha=args.alpha)


def _campaign_rows(d: Path) -> list[dict[str, Any]]:
    from .studies import campaign as C

    path = d / "missions.jsonl"
    if not path.is_file():
        raise RockerBogieError(
            f"{d}: no missions.jsonl (run 'rocker_bogie campaign run SPEC --out {d}' first)"
        )
    rows = C.read_rows(path)
    if not rows:
        raise RockerBogieError(f"{path}: no missions yet")
    return rows


def _print_campaign(rep: dict[str, Any]) -> None:
    if "verdict" in rep:
        for side in ("a", "b"):
            s = rep[side]
            lo, hi = s["ci95"]
            print(
                f"{side.upper()}: {s['arrived']}/{s['missions']} arrived "
                f"({s['success_rate']:.3f}, 95 % CI {lo:.3f}-{hi:.3f})"
            )
        print(f"{rep['test']}: p = {rep['p_value']:.4g}; {rep['verdict']}")
        return
    if "ran" in rep:
        print(
            f"{rep['campaign']}: ran {rep['ran']} missions, skipped {rep['skipped']} already done, "
            f"{rep['wall_s']:.1f} s"
        )
    r = rep["report"]
    lo, hi = r["success_ci95"]
    print(
        f"{r['arrived']}/{r['missions']} arrived: success rate {r['success_rate']:.3f} "
        f"(95 % CI {lo:.3f}-{hi:.3f})"
    )
    for k, v in r["failure_reasons"].items():
        print(f"  {k}: {v}")
    for key in ("arrived_time_s", "arrived_energy_J", "arrived_distance_m"):
        st = r[key]
        if st["n"]:
            print(f"  {key}: median {st['median']:.3g}, 10-90 % {st['p10']:.3g}-{st['p90']:.3g}")
    for k, v in rep.get("files", {}).items():
        print(f"  {k}: {v}")


def _print_study(rep: dict[str, Any]) -> None:
    if "fault_rows" in rep:
        print(f"{rep['study']}: {rep['vehicle']} on {rep['terrain']}, max {rep['measure']} by drive fault:")
        for r in rep["fault_rows"]:
            m = "none passed" if r["max_m"] is None else f"{r['max_m']:.2f} m"
            ch = "" if r["change_m"] is None or r["fault"] == "none" else f" ({r['change_m']:+.2f} m)"
            f = r["first_failure"]
            why = "" if f is None else f"; {f['size_m']:.2f} m {f['outcome']}"
            print(f"  {r['fault']:<28s} {m}{ch}{why}")
    elif "rows" not in rep:
        m = rep[f"max_{rep['measure']}_m"]
        print(
            f"{rep['study']}: {rep['vehicle']} on {rep['terrain']}: max {rep['measure']} "
            f"{'none passed' if m is None else f'{m:.2f} m'} (resolution {rep['resolution_m']} m, "
            f"{rep['traction_law']} traction)"
        )
        for t in rep["trials"]:
            print(
                f"  {t['size']:.3f} m  {t['outcome']:<12s} {t['sim_time_s']:6.1f} s  "
                f"work {t['work_J']:.3f} J  "
                f"efficiency {t['efficiency']}"
            )
        if "stance" in rep:
            st = rep["stance"]
            print("  over a gap wider than the tire, the hanging pair held by its stop:")
            for hang in ("front", "middle", "rear"):
                s = st[hang]
                if s is None:
                    print(f"    {hang:<6s} hanging: no stop lowers it")
                    continue
                print(
                    f"    {hang:<6s} hanging: drops {s['drop_m']:.3f} m, stands on {s['stands_on']:<13s} "
                    f"{'yes' if s['stands'] else 'no '} (CG {1000 * s['margin_m']:+.1f} mm inside)"
                )
            print(
                f"  stands in every phase: {'yes' if st['every_depth'] else 'no'} "
                "(needed to cross a gap wider than the tire deeper than the drops; "
                "each dropped wheel must then climb its drop)"
            )
    elif "vehicles" in rep:
        for r in rep["rows"]:
            print({k: v for k, v in r.items()})
    else:
        for r in rep["rows"]:
            print({k: v for k, v in r.items() if k != "trials"})
    for k, v in rep.get("files", {}).items():
        print(f"  {k}: {v}")


def urdf_render_report(args: argparse.Namespace) -> dict[str, Any]:
    """Place the rover and draw its URDF in that pose on the terrain (``--render``)."""
    from . import output
    from .ros.urdf import robot_urdf

    args.height, args.soil = None, None
    vehicle, terrain, x, y, yaw = _scenario(args)
    if x is None or y is None:
        raise RockerBogieError(f"terrain '{terrain.name}' names no start pose: give --x and --y")
    speed = 0.05
    yaw_rate = 0.0 if args.radius is None else float(yaw_rate_from_radius(args.radius, speed))
    placement, _ = steer_and_place(
        vehicle, terrain, float(x), float(y), float(yaw), speed=speed, yaw_rate=yaw_rate
    )
    cfg = placement.config
    path = output.plot_urdf_on_terrain(
        Path(args.render),
        robot_urdf(vehicle),
        placement.kinematics,
        cfg,
        terrain,
        title=f"{vehicle.name} (URDF) on {terrain.name}",
    )
    joints = dict(zip(["rocker_left", "rocker_right", "bogie_left", "bogie_right"], _vec(cfg.joints())))
    joints.update({f"{w}_steering": round(float(cfg.steering[k]), 9) for k, w in enumerate(WHEEL_NAMES)})
    joints.update({f"{w}_wheel": 0.0 for w in WHEEL_NAMES})
    return {
        "vehicle": vehicle.name,
        "terrain": terrain.name,
        "file": str(path),
        "pose": {"x": float(x), "y": float(y), "z": round(float(cfg.z), 9), "yaw": float(yaw)},
        "joints": joints,
    }


def bag_report(args: argparse.Namespace) -> dict[str, Any]:
    from .bags.merge import merge_bags
    from .bags.reader import BagReader
    from .bags.recover import recover_bag

    if args.bag_command == "recover":
        return recover_bag(args.bag)
    if args.bag_command == "merge":
        return merge_bags(args.output, args.inputs)
    if args.bag_command == "compare":
        from .bags.compare import compare_bags

        return compare_bags(
            args.a,
            args.b,
            args.topics,
            namespace_a=args.namespace_a,
            namespace_b=args.namespace_b,
            log_times=args.log_times,
        )
    r = BagReader(args.bag)
    rep = {
        "bag": str(r.path),
        "files": [f.name for f in r.files],
        "message_count": r.message_count,
        "start_s": r.start_ns * 1e-9,
        "duration_s": r.duration_ns * 1e-9,
        "topics": {t: {"type": i["type"], "count": i["count"]} for t, i in r.topics.items()},
    }
    if args.bag_command == "check":
        r.verify()
        rep["ok"] = True
    return rep


def _emit(rep: dict[str, Any], as_json: bool, printer) -> None:
    """One JSON object with --json, else the sub-command's short text."""
    if as_json:
        print(json_text(rep))
    else:
        printer(rep)


def _print_drive(rep: dict[str, Any]) -> None:
    print(
        f"{rep['vehicle']} on {rep['terrain']}: {rep['outcome']} after {rep['sim_time_s']:.1f} s, "
        f"{rep['distance_m']:.2f} m, energy {rep['energy_J']:.3f} J, efficiency {rep['efficiency']}"
    )
    for k in (
        "max_roll_rad",
        "max_pitch_rad",
        "min_normal_force_N",
        "max_sinkage_m",
        "stop_hits",
        "not_converged_steps",
        "rate_limited_steps",
    ):
        print(f"  {k}: {rep[k]}")
    for k, v in rep.get("files", {}).items():
        print(f"  {k}: {v}")


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "place":
            _emit(placement_report(args), args.json, _print_placement)
        elif args.command == "drive":
            _emit(drive_report(args), args.json, _print_drive)
        elif args.command == "study":
            _emit(study_report(args), args.json, _print_study)
        elif args.command == "campaign":
            rep = campaign_report(args)
            _emit(rep, args.json, _print_campaign)
        elif args.command == "bag":
            rep = bag_report(args)
            print(json_text(rep))
            if rep.get("identical") is False:  # bag compare: they differ
                return 1
        elif args.command == "urdf" and args.render:
            _emit(urdf_render_report(args), args.json, lambda rep: print(rep["file"]))
        elif args.command == "urdf":
            from .ros.urdf import robot_urdf

            sys.stdout.write(robot_urdf(load_vehicle(args.vehicle, _parse_sets(args.set))))
        elif args.command == "compile":
            import logging

            from .model import jit
            from .model.simulator import compile_model

            logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
            warm = jit.cache_is_warm()
            seconds = compile_model()
            rep = {
                "compiled": not warm,
                "seconds": round(seconds, 2),
                "cache": str(jit.cache_dir()),
                "jit": jit.jit_enabled(),
                "pruned": [str(p) for p in jit.prune_old_caches()],
            }
            print(
                json_text(rep)
                if args.json
                else f"model {'loaded' if warm else 'compiled'} in {seconds:.1f} s ({jit.cache_dir()})"
            )
        elif args.command == "presets":
            rep = {"vehicles": sorted(vehicle_presets()), "terrains": sorted(terrain_presets())}
            print(
                json_text(rep)
                if args.json
                else "vehicles: " + ", ".join(rep["vehicles"]) + "\nterrains: " + ", ".join(rep["terrains"])
            )
        elif args.command == "info":
            from . import __file__ as pkg_file, __version__
            from .resources import share_dir

            rep = {
                "version": __version__,
                "package": str(Path(pkg_file).resolve().parent),
                "share": str(share_dir().resolve()),
                "python": sys.executable,
            }
            print(json_text(rep) if args.json else "\n".join(f"{k}: {v}" for k, v in rep.items()))
    except (RockerBogieError, FileNotFoundError) as exc:
        print(f"rocker_bogie {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
