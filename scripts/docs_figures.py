"""Regenerate docs/performance.md, docs/validation.md and docs/figures/ (``make docs-figures``).

    python scripts/docs_figures.py [--skip-cold-start] [--jobs 2] [--docs-only]

Runs the benchmarks (benchmarks/step.py 200, benchmarks/lookahead.py over its 16 poses), a cold and a warm
start of the compiled model (``rocker_bogie compile`` in a fresh cache folder, then again), two
drives (terrain_I, hill_ahead), a climb search on terrain_I, a design compare over terrains I-VI
on rock and the path planner on hill_ahead; writes what they measured as JSON and their pictures
as PNG into docs/figures/, and the two pages from that JSON, with the machine they ran on. Nothing
in the pages is typed by hand but the text around the figures, kept here beside the code that
makes them. ``--skip-cold-start`` leaves out the cold compile (about 100 s on two cores);
``--docs-only`` rewrites the two pages from the JSON already in docs/figures/.
"""

from __future__ import annotations

import argparse
import ast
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

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FIGURES = DOCS / "figures"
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
MAKE = "make docs-figures"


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


def _optional(name: str):
    return read_json(name) if (FIGURES / name).is_file() else None


def read_json(name: str):
    path = FIGURES / name
    if not path.exists():
        raise SystemExit(f"{path.relative_to(ROOT)} is missing: run `{MAKE}` (without --docs-only)")
    return json.loads(path.read_text())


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


# ------------------------------------------------------------------------------------ pages

HEADER = (
    "<!-- Generated by `{make}` (scripts/docs_figures.py) from docs/figures/*.json. "
    "Do not edit by hand: change the script and run `{make}` again. -->\n"
)


def fmt(v, digits=2) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:,.{digits}f}"
    if isinstance(v, int) and not isinstance(v, bool):
        return f"{v:,}"
    return str(v)


def machine_lines(m: dict) -> list[str]:
    load = ", ".join(str(v) for v in m["load_average_at_start"])
    return [
        f"- {m['cores']} cores, {m['cpu']}; {m['os']}",
        f"- Python {m['python']}, numpy {m['numpy']}, numba {m['numba']}, matplotlib {m['matplotlib']}",
        f"- load average at the start (1, 5, 15 min): {load} (the machine may be shared: the figures "
        "are what this run got)",
    ]


#: The step's speed targets per terrain: real-time factor at B = 1, rover-steps/s at B = 256.
TARGETS = {"terrain_I": (500.0, 30000.0), "mars_random": (200.0, 10000.0)}


def step_section(step: dict) -> list[str]:
    steps = step["results"]["terrain_I"][0]["steps"]
    same = all(r["identical_runs"] for rows in step["results"].values() for r in rows)
    repeats = step["results"]["terrain_I"][0].get("repeats", 1)
    L = [
        "## Simulator step",
        "",
        f"`{step['command']}` (→ `figures/step.json`): B rovers batched in one `Simulator` "
        "(terrain_I: from 0.3 m before the ramp until the front wheels are on it; mars_random: "
        "random poses), 3 warm-up steps, then "
        f"{steps} timed steps of dt = {step['dt_s']} s; {repeats} runs from the same start, each "
        "doing the same work (identical final states: "
        f"{'yes' if same else 'no'}"
        "). The figures are the median run; the best run is beside it (other load on a shared "
        "machine only adds time). Not converged and rate limited count the steps of one run. The "
        "targets: B = 1 at least 500x real time on terrain_I and 200x on mars_random; B = 256 on "
        "2 cores at least 30,000 rover-steps/s on terrain_I and 10,000 on mars_random.",
        "",
        "| terrain | B | µs per rover-step | rover-steps per s | rover-steps per s (best run) | "
        "ms per batch step | real-time factor (B = 1) | not converged | rate limited |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    checks = []
    for terr, rows in step["results"].items():
        for r in rows:
            L.append(
                f"| {terr} | {r['B']} | {fmt(r['us_per_rover_step'], 1)} | "
                f"{fmt(r['rover_steps_per_s'], 0)} | {fmt(r['rover_steps_per_s_best'], 0)} | "
                f"{fmt(r['ms_per_batch_step'], 2)} | "
                f"{fmt(r['real_time_factor_per_rover'], 0)} | {r['not_converged_steps']} | "
                f"{r['rate_limited_steps']} |"
            )
        one = next(r for r in rows if r["B"] == 1)
        big = next(r for r in rows if r["B"] == 256)
        rtf, rate = one["real_time_factor_per_rover"], big["rover_steps_per_s"]
        want_rtf, want_rate = TARGETS.get(terr, (math.nan, math.nan))
        checks.append(
            f"{terr}: B = 1 runs {fmt(rtf, 0)}x real time ({'meets' if rtf >= want_rtf else 'misses'} "
            f"{fmt(want_rtf, 0)}x; best run {fmt(one['real_time_factor_best'], 0)}x), B = 256 "
            f"gives {fmt(rate, 0)} rover-steps/s ({'meets' if rate >= want_rate else 'misses'} "
            f"{fmt(want_rate, 0)}; best run {fmt(big['rover_steps_per_s_best'], 0)})"
        )
    return L + ["", "Against the targets: " + "; ".join(checks) + ".", ""]


def lookahead_section(look: dict) -> list[str]:
    poses = ", ".join(f"{p['terrain']} at {p['start']}" for p in look["per_pose"])
    L = [
        "## Look-ahead",
        "",
        f"`{look['command']}` (→ `figures/lookahead.json`): {look['candidates']} candidate points "
        f"{look['reach_m']} m away at headings within ±60° are judged by `evaluate_candidates` "
        f"(settle tolerance {fmt(look['joint_tolerance_N_m'], 2)} N m) on {look['threads']} threads "
        f"from {look['poses']} start pose(s) ({poses}); the verdicts at each base "
        f"time step are compared with a reference run ({look['reference']}). Wall time per evaluation of "
        f"all candidates, compile excluded (a warm-up runs first): the median of {look['repeats']} "
        "runs per pose (the same verdicts in every run: "
        f"{'yes' if all(r['identical_runs'] for r in look['results'].values()) else 'no'}); "
        "mean and worst over the poses.",
        "",
        "| base step | same reason as the reference | same ok / not ok | accepted | wall s (mean) | "
        "wall s (worst) | rover-steps per s |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for dt, r in look["results"].items():
        L.append(
            f"| {dt.removeprefix('dt=')} s | {100 * r['agreement_with_reference']:.1f} % | "
            f"{100 * r['ok_agreement_with_reference']:.1f} % | "
            f"{100 * r['ok_fraction']:.1f} % | {fmt(r['wall_s_mean'], 2)} | {fmt(r['wall_s_max'], 2)} | "
            f"{fmt(r['rover_steps_per_s'], 0)} |"
        )
    mars = [p for p in look["per_pose"] if p["terrain"] == "mars_random"]
    L += ["", "Per start pose, wall s at each base step:", ""]
    L += ["| terrain | start (x, y, yaw) | " + " | ".join(look["results"]) + " |"]
    L += ["| --- | --- | " + " | ".join("---:" for _ in look["results"]) + " |"]
    for p in look["per_pose"]:
        cells = " | ".join(fmt(p[dt]["wall_s"], 2) for dt in look["results"])
        L.append(f"| {p['terrain']} | {', '.join(fmt(v, 2) for v in p['start'])} | {cells} |")
    L += ["", "Disagreements with the reference (reference -> this step: candidates):", ""]
    for dt, r in look["results"].items():
        pairs = ", ".join(f"{k}: {v}" for k, v in r["disagreements"].items()) or "none"
        L.append(f"- {dt.removeprefix('dt=')} s: {pairs}")
    # The target: 64 candidates on mars_random in under 0.3 s, verdicts agreeing for 95 %.
    ok_steps = [dt for dt, r in look["results"].items() if r["agreement_with_reference"] >= 0.95]
    if mars and ok_steps:
        dt = max(ok_steps, key=lambda d: float(d.removeprefix("dt=")))
        worst = max(p[dt]["wall_s"] for p in mars)
        L += [
            "",
            f"Against the target (64 candidates on mars_random in under 0.3 s, the same verdict as "
            f"fine steps for at least 95 %): the coarsest step that agrees for 95 % is "
            f"{dt.removeprefix('dt=')} s, and there mars_random's poses took "
            f"{fmt(min(p[dt]['wall_s'] for p in mars), 2)} to {fmt(worst, 2)} s "
            f"({'meets' if worst < 0.3 else 'misses'} 0.3 s; best runs "
            f"{fmt(min(p[dt]['wall_s_best'] for p in mars), 2)} to "
            f"{fmt(max(p[dt]['wall_s_best'] for p in mars), 2)} s).",
        ]
    return L + [""]


def start_section(start: dict) -> list[str]:
    L = ["## Start-up: compiling and loading the model", ""]
    if "skipped" in start:
        return L + [f"Not measured in this run ({start['skipped']}).", ""]
    cold, warm = start["cold"], start["warm"]
    return L + [
        f"`{start['command']}`, run twice with the same fresh folder (→ `figures/start.json`): the first "
        "start after an install or an edit of `model/` compiles the kernels into the cache; every later "
        'start loads them. "Model ready" is '
        "what `compile_model` reports (placing and stepping one rover); the process wall time adds "
        "starting Python and importing the package.",
        "",
        "| start | model ready in (s) | process wall time (s) |",
        "| --- | ---: | ---: |",
        f"| cold (empty cache: compile) | {fmt(cold['seconds'], 1)} | {fmt(cold['process_wall_s'], 1)} |",
        f"| warm (cached: load) | {fmt(warm['seconds'], 1)} | {fmt(warm['process_wall_s'], 1)} |",
        "",
    ]


def lockstep_section(quick: dict | None, matrix: dict | None) -> list[str]:
    L = ["## Lockstep missions", ""]
    if quick is not None and "results" in quick:
        r = quick["results"]["default@max"]
        runs = r["runs"]
        L += [
            f"`{quick['command']}` (→ `figures/lockstep.json`): the default mission (`mission`, hill_ahead, "
            f"lockstep) with `--real-time-factor max`, kernels cached. It {r['outcome']} after "
            f"{fmt(r['sim_time_s'], 1)} s of simulated time; the runs gave the same figures: "
            f"{'yes' if r['all_same'] else 'NO'}.",
            "",
            "| run | the run: goal to rest (s) | start-up: processes to all joined (s) | whole command (s) |",
            "| --- | ---: | ---: | ---: |",
            *(
                f"| {k + 1} | {fmt(x['run_wall_s'])} | {fmt(x['startup_wall_s'])} "
                f"| {fmt(x['command_wall_s'])} |"
                for k, x in enumerate(runs)
            ),
            "",
        ]
    if matrix is not None and "results" in matrix:
        L += [
            f"`{matrix['command']}` (→ `figures/lockstep_matrix.json`, `make lockstep-matrix`): each mission "
            "three times at each real-time factor, the second run while both cores were busy with another "
            "process; every run's simulated-time figures compared with the first run's to the last bit, "
            "and its bag with the first run's message by message.",
            "",
            "| mission | real-time factor | outcome | simulated s | same figures and bags, all runs | "
            "run wall s (loaded run) |",
            "| --- | --- | --- | ---: | --- | --- |",
        ]
        for key, r in matrix["results"].items():
            m, rtf = key.split("@")
            walls = ", ".join(
                f"{fmt(x['run_wall_s'])}" + (" (loaded)" if x["loaded"] else "") for x in r["runs"]
            )
            L.append(
                f"| {m} | {rtf} | {r['outcome']} | {fmt(r['sim_time_s'], 1)} | "
                f"{'yes' if r['all_same'] else 'NO'} | {walls} |"
            )
        L.append("")
    return L


def runs_section(run: dict, drv: dict, climb: dict, cmp: dict, plan: dict) -> list[str]:
    L = [
        "## Drives, studies and the planner",
        "",
        "The runs behind the pictures of [validation.md](validation.md), with their wall time in this "
        "process (kernels already loaded).",
        "",
        "| run | command | simulated | wall time (s) |",
        "| --- | --- | --- | ---: |",
    ]
    for name, d in drv.items():
        s = d["summary"]
        L.append(
            f"| drive on {name} | `{d['command']}` | {fmt(s['sim_time_s'], 1)} s, {s['steps']} steps, "
            f"{s['outcome']} | {fmt(d['wall_s'], 1)} |"
        )
    L.append(
        f"| climb search on terrain_I | `{climb['command']}` | {len(climb['trials'])} trials | "
        f"{fmt(climb['wall_s'], 1)} |"
    )
    n_trials = sum(len(v["trials"]) for v in cmp["searches"].values())
    n_trials += sum(1 for r in cmp["rows"] for k in r if k.startswith("at_half_"))
    L.append(
        f"| compare, {len(cmp['rows'])} terrains on rock | `{cmp['command']}` | "
        f"{len(cmp['searches'])} searches, {n_trials} trials | {fmt(cmp['wall_s'], 1)} |"
    )
    L.append(
        f"| planner on hill_ahead | {plan['command']} | {fmt(plan['sim_time_s'], 1)} s, "
        f"{plan['steps']} steps, {len(plan['scans'])} scans | {fmt(plan['wall_s'], 1)} |"
    )
    parts = ", ".join(f"{k} {v:.0f} s" for k, v in run["parts_s"].items())
    return L + [
        "",
        f"The studies ran on {run['jobs']} local processes. The whole run, part by part: {parts}.",
        "",
    ]


def performance_page(run: dict) -> str:
    drv, climb, cmp, plan = (
        read_json(n) for n in ("drives.json", "study_climb_terrain_I.json", "compare.json", "planner.json")
    )
    L = [
        HEADER.format(make=MAKE),
        "# Performance",
        "",
        f"Every figure below was measured by one run of `{MAKE}`, which took {fmt(run['wall_s'], 0)} s "
        "in all, on this machine:",
        "",
        *machine_lines(run["machine"]),
        "",
        "Each section names the command that measured it; its JSON is in `docs/figures/`.",
        "",
    ]
    L += step_section(read_json("step.json"))
    L += lookahead_section(read_json("lookahead.json"))
    L += start_section(read_json("start.json"))
    L += lockstep_section(_optional("lockstep.json"), _optional("lockstep_matrix.json"))
    L += runs_section(run, drv, climb, cmp, plan)
    return "\n".join(L)


#: The physics checks the tests assert: per section, ``file::test`` at the start of a line and
#: what it checks on the indented lines below. The page is not written if a named test is gone.
CHECKS = {
    "Geometry, mass and placement (thesis Ch. II, Sec. 3.1, App. B)": """
test_params.py::test_presets_exist_and_match_table_5_2
    Rocky III's link lengths, masses, tire and gravity are Table 5.2's.
test_params.py::test_mass_properties_by_hand
    member masses (Eq. 3.1-3.4), the 4.9965 kg total, the bogie centroid, the body's box inertia
    (Eq. 3.7) and the bogie's pitch inertia about its pivot, all worked by hand.
test_params.py::test_total_inertia_at_zero_angles_is_symmetric_and_positive
    the rover's inertia tensor is symmetric, positive definite and has no left-right products.
test_terrain.py::test_interpolation_is_exact_on_planes
    height, gradient, normal and slope along a heading are exact on a plane (Eq. 2.2-2.4, Fig. 2.3).
test_terrain.py::test_triangles_hit_the_nodes_and_match_eq_2_4
    the triangle interpolation passes through the nodes, equals Eq. 2.4's plane and is continuous.
test_terrain.py::test_depth_scale_n_z_is_exact_on_planes_and_continuous_across_creases
    the depth scale n_z is exact on planes and continuous across cell edges and diagonals.
test_terrain.py::test_random_terrain_eq_2_1
    the random terrain follows Eq. 2.1's recurrence node by node, with its flat start corner and a
    third of the nodes rock.
test_terrain.py::test_the_thesis_mesh_rounds_lengths_down_to_decimetres_and_keeps_heights
    the thesis's 0.1 m mesh rounds feature lengths down and keeps heights (Sec. 5.1).
test_placement.py::test_flat_ground_geometry
    on flat ground all joints are zero, the centroid is r + e up and the contacts lie under the axles.
test_placement.py::test_flat_ground_static_forces_by_hand
    the six static normal forces on flat ground equal a hand solution of one side's force balance
    and its moment balances about the bogie and rocker pivots.
test_placement.py::test_ten_degree_slope_pitch_and_load_shift
    on a ±10° slope the body pitches by the slope, the joints stay zero, and the loads (by hand) move
    to the lower wheels, with f_t = f_c tan(alpha) (Eq. 3.11).
test_placement.py::test_side_slope_roll_equals_slope
    on a 15° side slope the body rolls 15° and the uphill side carries
    W/2 (1 - 2 (r + e) tan 15° / track) = 0.337 W.
test_placement.py::test_every_tire_touches_and_none_penetrates_on_rough_terrain
    on mars_random every rim touches the ground and none goes below it, checked by an independent
    finer scan; the differential mirrors the rockers.
test_placement.py::test_front_wheel_on_a_ramp_lifts_the_bogie
    with the front wheels on terrain I's ramp their contact angle is atan(0.5) and the bogies tilt
    nose up.
""",
    "Steering (Sec. 2.2)": """
test_steering.py::test_every_rolling_axis_meets_the_one_ackerman_axis
    for six- and four-wheel steering and every kind of goal, all six rolling axes pass through one
    Ackerman axis, the spin rates are |W| R / r and the lateral acceleration is V W (Eq. 2.22).
test_steering.py::test_thesis_case_one_angles_eq_2_14_2_16
    the steering angles of a left turn equal the thesis's closed form with z_AK (Eq. 2.14-2.17).
test_steering.py::test_turning_in_place_is_tangent_to_circles_about_the_centroid
    turning in place, every wheel is tangent to its circle about the centroid.
test_steering.py::test_spin_rate_includes_the_contact_angle_eq_2_20
    the spin rate is V / (r cos lambda) (Eq. 2.20).
""",
    "Contact and soil (Sec. 3.2-3.3)": """
test_dynamics.py::test_bekker_by_hand_eq_3_17
    sinkage 6.95 mm and resistance 0.549 N for 3 N on Rocky III's tire from Eq. 3.17 in lb and in,
    and the soil and tire springs in series (Eq. 3.23-3.24).
test_dynamics.py::test_contact_force_from_compression
    on a 10° plane the contact lies up-slope at the slope angle, its force k times the rim's depth.
test_dynamics.py::test_contact_force_is_continuous_as_a_wheel_presses_into_a_crease
    the contact force is Lipschitz (|dF| < 10 k |dz|) as a wheel is pressed into a V-shaped crease.
test_dynamics.py::test_contact_force_is_continuous_as_a_wheel_rolls_over_three_lobes
    rolling over 1 mm corrugations, touching three or four crests, force and angle change smoothly.
test_dynamics.py::test_a_wheel_over_a_slot_narrower_than_the_tire_rests_on_both_edges_at_any_depth
    a wheel over a 0.08 m slot rests on both edges whatever the depth, its vertical force matching
    the hand value 2 k (r - d) z / d (at most 7.55 N); with a rim it never falls through.
test_dynamics.py::test_the_rim_bears_past_the_tire_travel
    past the tire's travel the rim's stiffness adds to the tire's, by hand.
test_dynamics.py::test_sand_sinkage_and_resistance_match_bekker
    driving on flat sand, each wheel's sinkage and resistance match Eq. 3.17 at its load, the loads
    carry the weight, and the motor power is sum f_r v (Eq. 3.18-3.19).
""",
    "Traction (Sec. 3.1 and the optimal allocation)": """
test_traction.py::test_a_wheel_against_a_step_edge_is_held_by_the_smallest_common_ratio
    a wheel on a 40° edge is held by the smallest common ratio, 0.1115 by hand, every wheel at it.
test_traction.py::test_the_thesis_law_holds_the_same_edge_with_a_larger_ratio
    the thesis's C_p split needs a larger ratio on the same edge.
test_traction.py::test_on_flat_ground_the_demand_is_shared_in_proportion_to_the_loads
    on flat ground the optimal law shares the demand by load; the thesis's split gives C_p / 2 to each
    rear wheel and (1 - C_p) / 4 to each other (Eq. 3.14-3.15).
test_traction.py::test_on_a_uniform_slope_the_optimal_law_holds_each_tire_at_the_slope
    on a uniform 20° slope every tire is held at tan 20° and the forces sum to the weight; the
    thesis's law needs 1.5 tan 20° at the rear tires.
test_traction.py::test_friction_too_small_for_the_slope_is_reported_with_friction_binding
    with mu = 0.3 < tan 20° no allocation holds; each tire gives mu f_c and the shortfall is worked
    by hand.
test_traction.py::test_sand_resistance_takes_its_share_of_the_friction
    on sand a tire gives at most mu f_c - f_r (Eq. 3.20).
test_traction.py::test_the_motor_gives_less_torque_the_faster_it_turns
    the motor's torque falls linearly from 0.6 N m at stall to none at 3 rad/s.
""",
    "Quasi-static dynamics (Ch. III-IV)": """
test_dynamics.py::test_time_step_shrinks_with_speed
    the time step shrinks with speed as the controller's parameters say.
test_dynamics.py::test_traction_control_band
    the traction controller starts at m a_0 (Eq. 3.12), holds inside the speed band, grows below it
    and brakes above it.
test_dynamics.py::test_flat_rock_speed_settles_in_band_and_forces_carry_the_weight
    on flat rock the normal forces carry the weight within 1 % at every step, the speed stays in its
    band and the work is m v^2 / 2.
test_dynamics.py::test_forces_carry_the_weight_when_the_rim_bears
    with the rim bearing at rest the vertical forces still carry the weight within 1 %.
test_dynamics.py::test_moderate_slope_is_climbed_and_work_covers_potential_energy
    up a 10° slope the height gained is dx tan 10° and the work lies between the potential energy
    and 1.3 times it.
test_dynamics.py::test_on_flat_sand_the_motors_energy_goes_into_the_soil
    on flat sand the resistance work plus the kinetic energy equals the motor energy.
test_dynamics.py::test_efficiency_is_the_potential_energy_over_the_motors_energy_on_every_soil
    the efficiency is m_t g (height gained) over the energy on rock and sand (Sec. 5.2).
test_dynamics.py::test_a_ramp_steeper_than_friction_allows_is_not_climbed_and_the_rover_comes_to_rest
    with mu = 0.5 a 30° ramp (tan 0.577) stalls on friction and the rover comes to rest; a 25° one
    (tan 0.466) is climbed.
test_dynamics.py::test_a_rover_stalled_against_a_wall_comes_to_rest_instead_of_rocking
    a rover stalled against a wall too tall for its traction law rolls back and comes to rest.
test_dynamics.py::test_steep_side_slope_slips_laterally_and_a_gentle_one_does_not
    a 25° sand side slope slides the rover downhill; on a 10° rock one the tires hold.
test_dynamics.py::test_hill_under_one_side_rolls_the_rover_towards_the_other_side
    with the left wheels 5 cm up the rover rolls atan(0.05 / track), left side up only.
test_dynamics.py::test_prototype_stops_are_hit_where_the_geometry_says
    the prototype's ±0.23 rad bogie stops are reached, never passed, as its front wheel goes over a
    step down.
test_dynamics.py::test_a_bogie_on_one_wheel_tips_onto_the_other_and_rests_on_both
    a bogie lifted onto one wheel settles back onto both; allowed 0.01 rad it is held at the bound.
test_dynamics.py::test_relaxation_step_follows_the_moments_where_unstable_and_is_newton_where_stiff
    the settle's relaxation step, worked by hand on 2x2 systems, is Newton's step where stiff.
test_dynamics.py::test_the_unstable_mode_is_the_top_eigenpair_of_the_free_links
    the unstable mode is the top eigenpair of the symmetric part, by hand.
test_dynamics.py::test_turning_in_place
    turning in place at 0.2 rad/s the yaw is 0.2 t and the centroid stays put.
test_dynamics.py::test_batch_equals_single_runs
    a batch of rovers equals the same rovers run alone.
test_kernel_equivalence.py::test_drives_over_every_terrain_end_as_the_numpy_model_ended
    the compiled model ends drives over every terrain as the numpy model it replaced did.
test_kernel_equivalence.py::test_results_do_not_depend_on_the_thread_count
    results do not depend on the number of threads.
""",
    "Body and link interference": """
test_interference.py::test_a_ridge_under_the_body_touches_what_hangs_lowest_above_it
    a ridge under the body touches exactly the body and the rockers, as deep as the geometry says.
test_interference.py::test_a_peak_that_touches_the_frame_is_reported_with_its_part_and_time
    terrain IV's 0.25 m peak touches the frame at the peak's top; a 0.1 m one clears it.
""",
    "Planner (Sec. 4.4) and look-ahead": """
test_planner.py::test_roughness_is_the_average_absolute_slope_eq_4_43_and_ct_adds_eq_4_44
    on a 10° plane each ray's roughness is tan 10° |cos xi| (Eq. 4.43) and C_t adds C_t |xi|
    (Eq. 4.44).
test_planner.py::test_aim_point_eq_4_45_puts_wheel_one_half_a_width_left_of_the_ray
    the aim point puts wheel one half a width left of the ray (Eq. 4.45, corrected).
test_planner.py::test_fig_4_17_hill_in_the_way_ct_below_015_goes_around
    Fig. 4.17: with C_t = 0.1 the scan goes around hill_ahead's hill, with C_t = 1 over its top.
test_planner.py::test_planner_drives_the_model_rover_around_the_hill
    the planner steering the model rover reaches the goal within 0.1 m without climbing the hill.
test_lookahead.py::test_a_candidate_that_tips_is_rejected_and_a_flat_one_accepted
    a candidate up a 0.2 m ramp under one side tips (its roll below asin(0.2 / track)); one away from
    it is accepted.
test_lookahead.py::test_a_straight_run_on_flat_ground_takes_the_time_the_drive_law_gives
    a straight look-ahead run on flat ground takes 1 + 0.892 / 0.05 s, as the drive law gives.
""",
    "Design studies": """
test_studies.py::test_rocky_climbs_a_step_of_one_and_a_half_wheel_diameters_and_its_body_touches_the_edge
    Rocky III climbs a step of 1.5 wheel diameters (0.18 m), its body scraping the edge; 0.30 m
    stops it.
test_studies.py::test_the_thesis_traction_split_climbs_less_than_the_optimal_one
    the thesis's split stalls on friction at a 0.12 m step the optimal split climbs.
test_studies.py::test_a_crevasse_narrower_than_the_rim_is_crossed_at_any_depth
    a gap narrower than the rim (a dip of 0.021 m by hand) is crossed at any depth up to 1 m.
test_studies.py::test_crevasse_stances_hold_each_hanging_wheel_at_its_stop
    each stance over a gap with its hanging wheel at the stop, against axle heights written out from
    the link lengths (middle wheel: pitch 0.0773 rad, drop 0.0388 m) and the rest CG by hand.
test_studies.py::test_a_crevasse_wider_than_the_tire_tips_the_rover_where_its_stance_fails
    terrain V 0.3 m deep tips the prototype where its front stance fails; 0.04 m deep it rolls
    through.
test_studies.py::test_climb_search_is_monotone_and_finds_the_edge_to_the_resolution
    the climb search is monotone, finds the edge to its resolution, and every pass costs at least
    m g h.
""",
}


def parse_checks() -> list[tuple[str, list[tuple[str, str, str]]]]:
    """CHECKS as (section, [(file, test, what it checks)])."""
    out = []
    for title, text in CHECKS.items():
        rows: list[list[str]] = []
        for line in text.strip("\n").splitlines():
            if line.startswith(" "):
                rows[-1][2] = (rows[-1][2] + " " + line.strip()).strip()
            else:
                f, t = line.split("::")
                rows.append([f, t, ""])
        out.append((title, [tuple(r) for r in rows]))
    return out


def check_tests() -> dict[str, int]:
    """Every test CHECKS names exists (a top-level ``def test_...`` in its file); tests per file."""
    checks = parse_checks()
    names: dict[str, set[str]] = {}
    for f in {f for _, rows in checks for f, _, _ in rows}:
        tree = ast.parse((ROOT / "test" / f).read_text())
        names[f] = {
            n.name for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")
        }
    missing = [f"{f}::{t}" for _, rows in checks for f, t, _ in rows if t not in names[f]]
    if missing:
        raise SystemExit("validation.md would name tests that do not exist: " + ", ".join(missing))
    return {f: len(n) for f, n in sorted(names.items())}


def energy(s: dict) -> str:
    """A drive's energy in words: height gained and efficiency, or the energy alone on the level."""
    if s["efficiency"] is None:
        return f"{fmt(s['energy_J'], 2)} J of motor energy for no net height (efficiency undefined)"
    return (
        f"height gained {fmt(s['height_gain_m'], 3)} m for {fmt(s['energy_J'], 2)} J "
        f"(efficiency m g h / energy {fmt(s['efficiency'], 2)})"
    )


def drive_section(name: str, d: dict) -> list[str]:
    s, deg = d["summary"], math.degrees
    return [
        f"### A drive on {name}",
        "",
        f"`{d['command']}`: Rocky III from {d['start'][:2]} to wheel one at {d['goal']}, straight at "
        f"the goal with the optimal traction law. Outcome {s['outcome']} after "
        f"{fmt(s['sim_time_s'], 1)} s and {fmt(s['distance_m'], 2)} m; {energy(s)}; largest roll "
        f"{deg(s['max_roll_rad']):.1f}°, pitch {deg(s['max_pitch_rad']):.1f}°; smallest normal force "
        f"{fmt(s['min_normal_force_N'], 2)} N; {s['not_converged_steps']} of {s['steps']} steps "
        "unconverged.",
        "",
        f"![side profile on {name}](figures/{d['files'][0]})",
        "",
        "The side profile: the terrain under the left wheels' track and the left side of the rover "
        "drawn at six moments (colour: time).",
        "",
        f"![time series on {name}](figures/{d['files'][1]})",
        "",
        "Joint angles, roll and pitch (REP-103: pitch is positive nose down, so climbing is negative), "
        "the six normal forces, forward speed and total motor power against time.",
        "",
    ]


def studies_section(climb: dict, cmp: dict) -> list[str]:
    m = climb["max_height_m"]
    fails = ", ".join(sorted({t["outcome"] for t in climb["trials"] if not t["passed"]}))
    a, b = cmp["vehicles"]
    L = [
        "### A climb search",
        "",
        f"`{climb['command']}`: terrain I's ramp raised from {climb['trials'][0]['size']} m in 0.04 m "
        f"steps, refined to {climb['resolution_m']} m: the highest ramp Rocky III gets over is "
        f"{fmt(m, 2)} m ({'monotone' if climb['monotone'] else 'not monotone'}; the failures: {fails}).",
        "",
        "![climb search on terrain I](figures/study_climb_terrain_I.png)",
        "",
        "Efficiency (m g h over motor energy) of every height that got over, and the heights that failed.",
        "",
        "### Two designs compared",
        "",
        f"`{cmp['command']}`: {a} against {b} over terrains I-VI on rock. Left: the largest height "
        "(I-IV) or depth (V, VI) each gets over; right: efficiency (I, II) or average power (III-VI) of "
        "both at half the smaller maximum, over the feature window (from wheel one on the feature's "
        "first node to every wheel past its last, as the thesis measures; docs/model.md Sec. 19). The "
        "whole run's figure, flat approach and departure included, is in brackets.",
        "",
        "![largest sizes](figures/compare_max.png) ![at half the smaller maximum](figures/compare_half.png)",
        "",
        f"| terrain | measure | {a} (m) | {b} (m) | change | at half: {a} | {b} |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in cmp["rows"]:
        ch = r["change_percent"]
        L.append(
            f"| {r['terrain']} | {r['measure']} | {fmt(r['max_' + a])} | {fmt(r['max_' + b])} | "
            f"{'-' if ch is None else f'{ch:+.0f} %'} | {_half_text(r, a)} | {_half_text(r, b)} |"
        )
    return L + [""]


def _half_text(row: dict, name: str) -> str:
    """A design's figure at half the smaller maximum: over the window (the whole run's)."""
    h = row.get(f"at_half_{name}")
    if not h:
        return "-"
    from rocker_bogie_sim.studies.runner import half_figure

    key = half_figure(row["terrain"])
    unit = "" if key == "efficiency" else " W"
    whole = (h.get("whole_run") or {}).get(key)
    return f"{fmt(h.get(key), 3)}{unit} ({fmt(whole, 3)}) at {fmt(h['size'], 3)} m" + (
        "" if h["passed"] else ", failed"
    )


def planner_section(plan: dict) -> list[str]:
    prm = plan["params"]
    around = [s for s in plan["scans"] if abs(s["taken_heading_deg"] - s["direct_heading_deg"]) > 1.0]
    return [
        "### The planner's rays",
        "",
        f"The horizon-slope scan (view {prm['view_angle_deg']:.0f}°, horizon {prm['horizon_m']} m, "
        f"C_t = {prm['central_tendency']}) steering the model rover on {plan['terrain']} from the "
        f"mission's start {plan['start'][:2]} to {plan['goal']}, without the look-ahead's veto "
        f"({plan['command']}). {len(plan['scans'])} scans of {plan['scans'][0]['rays']} rays; "
        f"{len(around)} took a ray off the direct line to go around the 0.3 m hill. Outcome "
        f"{plan['outcome']} after {fmt(plan['sim_time_s'], 1)} s, wheel one "
        f"{fmt(plan['wheel_one_to_goal_m'], 3)} m from the goal; the ground under the centre of gravity "
        f"never rose above {fmt(plan['max_cg_ground_height_m'], 3)} m.",
        "",
        "![planner scans on hill_ahead](figures/planner_hill_ahead.png)",
        "",
        "Each ray is coloured by its cost, the mean absolute slope along it plus C_t times its angle off "
        "the direct line (Eq. 4.43-4.44); the black ray is the one each scan took, the dashed line the "
        "path of the centre of gravity.",
        "",
    ]


def validation_page(run: dict) -> str:
    counts = check_tests()
    drv, climb, cmp, plan = (
        read_json(n) for n in ("drives.json", "study_climb_terrain_I.json", "compare.json", "planner.json")
    )
    L = [
        HEADER.format(make=MAKE),
        "# Validation",
        "",
        "What the tests assert about the physics, against values worked by hand or invariants the code "
        "does not enforce by construction, and pictures of the model at work. The pictures and their "
        f"numbers come from one run of `{MAKE}` (machine and timings: [performance.md](performance.md)); "
        "`make test` runs the checks.",
        "",
        "## The checks",
        "",
    ]
    for title, rows in parse_checks():
        L += [f"### {title}", "", *(f"- `{f}::{t}`: {text}" for f, t, text in rows), ""]
    per_file = ", ".join(f"{f} {n}" for f, n in counts.items())
    L += [f"Tests per file (all of them, not only those listed): {per_file}.", "", "## Pictures", ""]
    for name, d in drv.items():
        L += drive_section(name, d)
    L += studies_section(climb, cmp)
    L += planner_section(plan)
    return "\n".join(L)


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
