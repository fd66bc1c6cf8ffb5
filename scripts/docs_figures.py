"""Regenerate docs/performance.md, docs/validation.md and docs/figures/ (``make docs-figures``).

    python scripts/docs_figures.py [--skip-cold-start] [--jobs 2] [--docs-only]

Runs the benchmarks (benchmarks/step.py 200, benchmarks/lookahead.py over its 16 poses), a cold and a warm
start of the compiled model (``rocker_bogie compile`` in a fresh cache folder, then again), two
drives (terrain_I, hill_ahead), a climb search on terrain_I, a design compare over terrains I-VI
on rock and the path planner on hill_ahead; writes what they measured as JSON and their pictures
as PNG into docs/figures/, and the two pages from that JSON, with the machine they ran on. Nothing
in the pages is typed by hand but the text around the figures, kept beside the code that makes
them in scripts/docs_figures_pages.py. ``--skip-cold-start`` leaves out the cold compile (about
100 s on two cores); ``--docs-only`` rewrites the two pages from the JSON already in docs/figures/.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from docs_figures_pages import (  # scripts/ is the script's own directory
    DOCS,
    FIGURES,
    MAKE,
    ROOT,
    check_tests,
    performance_page,
    read_json,
    validation_page,
)

DPI = 90
# No process started here creates an rclpy context, but DDS stays on loopback all the same.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(101 + os.getpid() % 100))
os.environ.setdefault("MPLBACKEND", "Agg")

#: ``rocker_bogie`` as a subprocess of this interpreter (the console script of the same install).
CLI = [
    sys.executable,
    "-c",
    "import sys; from rocker_bogie_sim.cli import main; sys.exit(main(sys.argv[1:]))",
]
DRIVES = ("terrain_I", "hill_ahead")
COMPARE_TERRAINS = ("terrain_I", "terrain_II", "terrain_III", "terrain_IV", "terrain_V", "terrain_VI")
VEHICLES = ("rocky3", "chottiner_1992_recommended")


# ------------------------------------------------------------------------------------ machine


def machine() -> dict:
    """Cores, CPU model, OS, Python and the numeric packages' versions, and the load at the start."""
    import matplotlib
    import numba

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cores": os.cpu_count(),
        "cpu": cpu,
        "os": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "matplotlib": matplotlib.__version__,
        "load_average_at_start": [round(v, 2) for v in os.getloadavg()],
    }


def write_json(name: str, obj) -> Path:
    from rocker_bogie_sim.cli import json_text

    path = FIGURES / name
    path.write_text(json_text(obj) + "\n")
    return path


def run_command(cmd: list[str], env: dict | None = None) -> tuple[dict, float]:
    """Run ``cmd`` from the repository root: its stdout parsed as one JSON object, and its wall time (s)."""
    t0 = time.perf_counter()
    res = subprocess.run(cmd, cwd=ROOT, env={**os.environ, **(env or {})}, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stderr[-3000:]}")
    return json.loads(res.stdout), round(wall, 2)


# ------------------------------------------------------------------------------------ measuring


def benchmarks() -> None:
    out, wall = run_command([sys.executable, "benchmarks/step.py", "200"])
    write_json("step.json", {"command": "python benchmarks/step.py 200", "wall_s": wall, **out})
    out, wall = run_command([sys.executable, "benchmarks/lookahead.py"])
    write_json("lookahead.json", {"command": "python benchmarks/lookahead.py", "wall_s": wall, **out})


def lockstep() -> None:
    """The default mission as fast as the barrier allows, three runs (the wall time of a run,
    its start-up, and whether the runs gave the same figures)."""
    cmd = [
        "benchmarks/lockstep.py",
        "--missions",
        "default",
        "--rtf",
        "max",
        "--runs",
        "3",
        "--loaded-run",
        "0",
    ]
    out, wall = run_command([sys.executable, *cmd])
    write_json("lockstep.json", {"command": "python " + " ".join(cmd), "wall_s": wall, **out})


def start_times(skip: bool) -> None:
    """The model compiled into an empty cache folder (a first start after an install or an edit
    of model/), then loaded from it (every later start), each in a new process."""
    if skip:
        write_json("start.json", {"skipped": "--skip-cold-start"})
        return
    cache = tempfile.mkdtemp(prefix="rocker_bogie_cache_")
    try:
        env = {"ROCKER_BOGIE_CACHE_DIR": cache}
        cold, cold_wall = run_command(CLI + ["compile", "--json"], env)
        warm, warm_wall = run_command(CLI + ["compile", "--json"], env)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    write_json(
        "start.json",
        {
            "command": "ROCKER_BOGIE_CACHE_DIR=$(mktemp -d) rocker_bogie compile --json",
            "cold": {**cold, "process_wall_s": cold_wall},
            "warm": {**warm, "process_wall_s": warm_wall},
        },
    )


def drives() -> None:
    """What ``rocker_bogie drive --terrain T --out DIR --plot`` runs, for each of DRIVES, in this
    process: its summary, and its side profile and time series at DPI."""
    from rocker_bogie_sim import output
    from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
    from rocker_bogie_sim.model.simulator import Simulator
    from rocker_bogie_sim.model.terrain import load_terrain

    vehicle = load_vehicle("rocky3")
    res = {}
    for name in DRIVES:
        terrain = load_terrain(name)
        s, g = terrain.scenario["start"], terrain.scenario["goal"]
        t0 = time.perf_counter()
        sim = Simulator(vehicle, terrain, ControllerParams(max_time=300.0, traction_law="optimal"), batch=1)
        sim.reset(s["x"], s["y"], s.get("yaw", 0.0), goal=(g["x"], g["y"]))
        records = sim.run()
        wall = time.perf_counter() - t0
        summary = sim.summary()[0]
        rec = output.rover_slice(records)
        side = output.plot_side_profile(
            FIGURES / f"drive_{name}_side.png",
            vehicle,
            terrain,
            rec,
            dpi=DPI,
            title=f"{vehicle.name} on {name}: {summary['outcome']}",
        )
        series = output.plot_time_series(
            FIGURES / f"drive_{name}_series.png", rec, dpi=DPI, title=f"{vehicle.name} on {name}"
        )
        res[name] = {
            "command": f"rocker_bogie drive --terrain {name} --out DIR --plot",
            "wall_s": round(wall, 2),
            "start": [s["x"], s["y"], s.get("yaw", 0.0)],
            "goal": [g["x"], g["y"]],
            "summary": summary,
            "files": [side.name, series.name],
        }
    write_json("drives.json", res)


def studies(jobs: int) -> None:
    """``rocker_bogie study climb --terrain terrain_I`` and ``rocker_bogie study compare`` over
    COMPARE_TERRAINS on rock, with the command line's default search."""
    from rocker_bogie_sim.studies import report
    from rocker_bogie_sim.studies.runner import Runner, climb_like, compare
    from rocker_bogie_sim.studies.trials import SearchSpec

    spec = SearchSpec(0.02, 0.30, 0.04, 0.01)
    with Runner(jobs=jobs) as runner:
        t0 = time.perf_counter()
        climb = climb_like("climb", terrain="terrain_I", spec=spec, max_time=150.0, runner=runner)
        climb_wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        cmp = compare(
            list(VEHICLES),
            terrains=list(COMPARE_TERRAINS),
            soils=["rock"],
            spec=spec,
            max_time=150.0,
            runner=runner,
        )
        cmp_wall = time.perf_counter() - t0
    report.plot_search(climb, FIGURES / "study_climb_terrain_I.png", dpi=DPI)
    write_json(
        "study_climb_terrain_I.json",
        {
            "command": f"rocker_bogie study climb --terrain terrain_I --jobs {jobs} --out DIR",
            "wall_s": round(climb_wall, 2),
            **climb,
        },
    )
    with tempfile.TemporaryDirectory() as tmp:
        report.write_compare(cmp, Path(tmp), dpi=DPI)
        for png in ("compare_max.png", "compare_half.png"):
            shutil.copy(Path(tmp) / png, FIGURES / png)
    searches = {
        k: {"max": r["max"], "trials": [[t["size"], t["outcome"]] for t in r["trials"]]}
        for k, r in cmp["searches"].items()
    }
    command = (
        f"rocker_bogie study compare --terrains {' '.join(COMPARE_TERRAINS)} --soils rock "
        f"--jobs {jobs} --out DIR"
    )
    write_json(
        "compare.json",
        {
            "command": command,
            "wall_s": round(cmp_wall, 2),
            **{k: v for k, v in cmp.items() if k != "searches"},
            "searches": searches,
        },
    )


def planner() -> None:
    """The horizon-slope-scan planner alone (no look-ahead veto) driving the model rover on
    hill_ahead from the mission's start to its goal, with the path planner node's default
    parameters, as test_planner.py drives it; every scan kept and drawn over the height map."""
    from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
    from rocker_bogie_sim.model.planner import HorizonPlanner, PlannerParams
    from rocker_bogie_sim.model.simulator import RUNNING, Simulator
    from rocker_bogie_sim.model.steering import wheel_one_steering
    from rocker_bogie_sim.model.terrain import load_terrain

    vehicle, terrain = load_vehicle("rocky3"), load_terrain("hill_ahead")
    s, g = terrain.scenario["start"], terrain.scenario["goal"]
    prm = PlannerParams()
    t0 = time.perf_counter()
    sim = Simulator(vehicle, terrain, ControllerParams(max_time=400.0))
    sim.reset(s["x"], s["y"], s.get("yaw", 0.0))
    pl = HorizonPlanner(terrain, prm, vehicle.track)
    pl.set_goal((g["x"], g["y"]))
    scans, path, mode = [], [], "idle"
    while sim.status[0] == RUNNING:
        cg = np.array([sim.config.x[0], sim.config.y[0]])
        w1 = sim.contact.point[0, 0, :2]
        path.append(cg)
        d = pl.update(cg, w1)
        if d.mode == "plan":
            scan = pl.scan(cg)
            d = pl.choose(scan)
            scans.append((scan, d.ray))
        mode = d.mode
        if mode not in ("follow", "home"):
            break
        steer = float(wheel_one_steering(w1, sim.config.yaw[0], d.aim, prm.max_steer))
        sim.set_command(speed=pl.speed_goal(w1), wheel_one_angle=steer)
        sim.step()
    wall = time.perf_counter() - t0
    path = np.array(path)
    heights = terrain.height(path[:, 0], path[:, 1])
    plot_scans(FIGURES / "planner_hill_ahead.png", terrain, scans, path, (g["x"], g["y"]))

    def scan_json(sc, k):
        return {
            "origin": sc.origin.tolist(),
            "rays": len(sc.heading),
            "on_map": int(sc.on_map.sum()),
            "taken_heading_deg": round(math.degrees(sc.heading[k]), 1),
            "direct_heading_deg": round(math.degrees(sc.heading[sc.direct]), 1),
            "taken_cost": float(sc.cost[k]),
            "direct_cost": float(sc.cost[sc.direct]),
            "taken_roughness": float(sc.roughness[k]),
            "direct_roughness": float(sc.roughness[sc.direct]),
        }

    write_json(
        "planner.json",
        {
            "command": "the planner in the loop with the simulator, as test_planner.py's "
            "test_planner_drives_the_model_rover_around_the_hill",
            "wall_s": round(wall, 2),
            "terrain": terrain.name,
            "start": [s["x"], s["y"], s.get("yaw", 0.0)],
            "goal": [g["x"], g["y"]],
            "params": {
                "view_angle_deg": math.degrees(prm.view_angle),
                "horizon_m": prm.horizon,
                "resolution_m": prm.resolution,
                "central_tendency": prm.central_tendency,
            },
            "outcome": mode,
            "sim_time_s": float(sim.time[0]),
            "steps": len(path),
            "wheel_one_to_goal_m": float(np.hypot(*(sim.contact.point[0, 0, :2] - [g["x"], g["y"]]))),
            "max_cg_ground_height_m": float(np.nanmax(heights)),
            "scans": [scan_json(sc, k) for sc, k in scans],
            "files": ["planner_hill_ahead.png"],
        },
    )


def plot_scans(path: Path, terrain, scans, cg_path: np.ndarray, goal) -> Path:
    """The height map, every scan's rays coloured by their Eq. 4.44 cost (off-map rays grey),
    the ray each scan took in black, and the path of the centre of gravity."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    X, Y = terrain.node_xy()
    H = terrain.heights
    fig, ax = plt.subplots(figsize=(8.6, 5.0))
    ax.contourf(X, Y, H, levels=12, cmap="Greys", alpha=0.6)
    low, top = float(H.min()), float(H.max())
    if top > low:
        lines = ax.contour(X, Y, H, levels=np.linspace(low, top, 7)[1:], colors="0.35", linewidths=0.6)
        ax.clabel(lines, fmt="%.2f m", fontsize=7)
    costs = np.concatenate([sc.cost[sc.on_map] for sc, _ in scans])
    norm = plt.Normalize(float(costs.min()), float(costs.max()))
    for sc, k in scans:
        on = sc.on_map
        rays = LineCollection(list(sc.samples[on]), cmap="plasma", norm=norm, linewidths=1.3)
        rays.set_array(sc.cost[on])
        ax.add_collection(rays)
        if (~on).any():
            ax.add_collection(
                LineCollection(list(sc.samples[~on]), colors="0.6", linewidths=0.8, linestyles=":")
            )
        ax.plot(*sc.samples[k].T, color="k", lw=2.4)
        ax.plot(*sc.origin, "ko", ms=4)
    fig.colorbar(
        rays, ax=ax, label="ray cost: mean |slope| + C_t |angle off the goal|", fraction=0.035, pad=0.02
    )
    ax.plot(cg_path[:, 0], cg_path[:, 1], color="tab:blue", lw=1.6, ls="--", label="centre of gravity driven")
    ax.plot(*goal, "r*", ms=14, label="goal (wheel one)")
    ax.plot([], [], color="k", lw=2.4, label="ray taken by each scan")
    x0, x1, y0, y1 = terrain.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        f"horizon-slope scans on {terrain.name} (grey: height): {len(scans)} scans of "
        f"{len(scans[0][0].heading)} rays"
    )
    ax.legend(loc="lower left", fontsize=8, framealpha=0.8)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------------ main


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="processes for the studies")
    ap.add_argument(
        "--skip-cold-start",
        action="store_true",
        help="do not measure the cold compile (about 100 s on two cores)",
    )
    ap.add_argument("--docs-only", action="store_true", help="rewrite the pages from docs/figures/*.json")
    a = ap.parse_args()
    FIGURES.mkdir(parents=True, exist_ok=True)
    check_tests()  # before spending minutes measuring
    t0 = time.perf_counter()
    if not a.docs_only:
        m = machine()
        parts = {}
        for name, fn in (
            ("benchmarks", benchmarks),
            ("start", lambda: start_times(a.skip_cold_start)),
            ("lockstep", lockstep),
            ("drives", drives),
            ("studies", lambda: studies(a.jobs)),
            ("planner", planner),
        ):
            t = time.perf_counter()
            fn()
            parts[name] = round(time.perf_counter() - t, 1)
            print(f"{name}: {parts[name]} s", file=sys.stderr)
        write_json(
            "run.json",
            {
                "command": MAKE,
                "wall_s": round(time.perf_counter() - t0, 1),
                "parts_s": parts,
                "jobs": a.jobs,
                "machine": m,
            },
        )
    run = read_json("run.json")
    (DOCS / "performance.md").write_text(performance_page(run))
    (DOCS / "validation.md").write_text(validation_page(run))
    for png in sorted(FIGURES.glob("*.png")):
        print(f"{png.relative_to(ROOT)}: {png.stat().st_size // 1024} kB", file=sys.stderr)
    print(
        f"docs/performance.md, docs/validation.md written ({time.perf_counter() - t0:.0f} s)", file=sys.stderr
    )


if __name__ == "__main__":
    main()
