"""The argument parser of the offline command line ``rocker_bogie`` (``cli.main`` runs it):
one function a sub-command."""

from __future__ import annotations

import argparse
from pathlib import Path

from .model.params import TRACTION_LAWS, WHEEL_NAMES

__all__ = ["build_parser"]


def _fault_arg(parser: argparse.ArgumentParser) -> None:
    """The repeatable ``--fault PART.KIND=FAULT`` argument."""
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="PART.KIND=FAULT",
        help="a fault: <wheel>.drive=free|locked|torque_limit(T N m), <wheel>.steering=stuck(A rad) or "
        "<wheel>.soil=sand|rock, bogie_left|bogie_right.stop=broken, e.g. --fault front_right.drive=locked "
        "(repeatable; wheels: " + ", ".join(WHEEL_NAMES) + ")",
    )


def _common(parser: argparse.ArgumentParser) -> None:
    """The arguments of ``place`` and ``drive``: the vehicle with its overrides and faults, the
    terrain with its feature height (m) and soil, ``--json``."""
    parser.add_argument(
        "--vehicle",
        default="rocky3",
        help="vehicle preset or YAML file (presets: %(choices)s)"
        if False
        else "vehicle preset name or YAML file (default rocky3)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a vehicle parameter, e.g. --set b=0.12 (repeatable)",
    )
    _fault_arg(parser)
    parser.add_argument(
        "--terrain", default="flat", help="terrain preset name, terrain YAML, or .npy/.csv/.png height map"
    )
    parser.add_argument(
        "--height",
        type=float,
        default=None,
        help="override the terrain preset's main feature height (or crevasse depth), m",
    )
    parser.add_argument("--soil", choices=("rock", "sand"), default=None, help="override the terrain's soil")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def build_parser() -> argparse.ArgumentParser:
    """The ``rocker_bogie`` parser: place, drive, urdf, compile, presets, info, bag, campaign, study."""
    parser = argparse.ArgumentParser(
        prog="rocker_bogie", description="Rocker-bogie rover model (Chottiner 1992), offline."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    _place_parser(sub)
    _drive_parser(sub)
    _urdf_parser(sub)
    _tool_parsers(sub)
    _bag_parser(sub)
    _campaign_parser(sub)
    _study_parser(sub)
    return parser


def _place_parser(sub) -> None:
    """``place``: a planar pose on the terrain, the steering it is placed with."""
    pl = sub.add_parser(
        "place",
        help="place the rover on the terrain at a planar pose and report its configuration and static forces",
    )
    _common(pl)
    pl.add_argument("--x", type=float, default=None, help="body centroid x, m (default: the terrain's start)")
    pl.add_argument("--y", type=float, default=None, help="body centroid y, m (default: the terrain's start)")
    pl.add_argument(
        "--yaw", type=float, default=None, help="heading, rad CCW from +x (default: the terrain's start)"
    )
    pl.add_argument("--speed", type=float, default=0.0, help="forward speed goal for the steering, m/s")
    goal = pl.add_mutually_exclusive_group()
    goal.add_argument("--steer", type=float, default=None, help="wheel one's steering angle, rad")
    goal.add_argument("--radius", type=float, default=None, help="turning radius of the centroid, m (+ left)")
    goal.add_argument(
        "--yaw-rate", type=float, default=None, help="yaw rate, rad/s (with --speed 0: turn in place)"
    )


def _drive_parser(sub) -> None:
    """``drive``: the start, the goal, the controller's speed, step and traction law, the output."""
    dr = sub.add_parser(
        "drive", help="drive the rover to a goal with the quasi-static dynamics; print a summary"
    )
    _common(dr)
    dr.add_argument(
        "--goal",
        type=float,
        nargs=2,
        metavar=("X", "Y"),
        default=None,
        help="wheel one's destination, m (default: the terrain's goal)",
    )
    dr.add_argument(
        "--x", type=float, default=None, help="start: body centroid x, m (default: the terrain's start)"
    )
    dr.add_argument("--y", type=float, default=None, help="start: body centroid y, m")
    dr.add_argument("--yaw", type=float, default=None, help="start heading, rad")
    dr.add_argument(
        "--speed", type=float, default=None, help="forward-speed goal, m/s (band [v, v + 0.01]; default 0.05)"
    )
    dr.add_argument("--dt", type=float, default=None, help="base time step, s (default 0.05)")
    dr.add_argument("--max-time", type=float, default=300.0, help="simulated time limit, s (default 300)")
    dr.add_argument(
        "--traction",
        choices=TRACTION_LAWS,
        default="optimal",
        help="traction law: optimal (the allocation that minimises the largest ratio of tractive to "
        "normal force) or thesis (Chottiner's C_p split); default optimal",
    )
    dr.add_argument("--out", default=None, help="folder for run.csv, run.npz, summary.json (and the plots)")
    dr.add_argument(
        "--plot", action="store_true", help="also write side_profile.png and time_series.png into --out"
    )
    dr.add_argument(
        "--progress", action="store_true", help="show the progress bar even when stderr is not a terminal"
    )


def _urdf_parser(sub) -> None:
    """``urdf``: the vehicle, and with ``--render`` the terrain and pose it is drawn in."""
    ur = sub.add_parser(
        "urdf", help="print the rover's URDF (what the simulator publishes on robot_description)"
    )
    ur.add_argument("--vehicle", default="rocky3", help="vehicle preset name or YAML file (default rocky3)")
    ur.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="override a vehicle parameter"
    )
    ur.add_argument(
        "--render",
        default=None,
        metavar="PNG",
        help="instead: place the rover on --terrain and draw the URDF in that pose (matplotlib 3D)",
    )
    ur.add_argument(
        "--terrain", default="hill_ahead", help="with --render: terrain preset or file (default hill_ahead)"
    )
    ur.add_argument(
        "--x",
        type=float,
        default=None,
        help="with --render: body centroid x, m (default: the terrain's start)",
    )
    ur.add_argument("--y", type=float, default=None, help="with --render: body centroid y, m")
    ur.add_argument("--yaw", type=float, default=None, help="with --render: heading, rad")
    ur.add_argument(
        "--radius", type=float, default=None, help="with --render: steer for this turning radius, m (+ left)"
    )
    ur.add_argument(
        "--json", action="store_true", help="with --render: print the pose and joint angles as JSON"
    )


def _tool_parsers(sub) -> None:
    """``compile``, ``presets`` and ``info``: each only ``--json``."""
    cmp = sub.add_parser(
        "compile",
        help="compile the model's kernels now (or load them from the cache); prints how long it took",
    )
    cmp.add_argument("--json", action="store_true")
    lst = sub.add_parser("presets", help="list vehicle and terrain presets")
    lst.add_argument("--json", action="store_true")
    inf = sub.add_parser("info", help="where this package and its data are installed")
    inf.add_argument("--json", action="store_true")


def _bag_parser(sub) -> None:
    """``bag``: info, check, recover, merge, compare."""
    bag = sub.add_parser(
        "bag", help="bag tools: info, check, recover (after a killed recorder), merge, compare"
    )
    bsub = bag.add_subparsers(dest="bag_command", required=True)
    bi = bsub.add_parser("info", help="topics, types, counts, duration (JSON)")
    bi.add_argument("bag")
    bc = bsub.add_parser("check", help="read every message, checking chunk CRCs and the v9 metadata")
    bc.add_argument("bag")
    br = bsub.add_parser(
        "recover",
        help="restore a bag whose recorder was killed: all complete chunks kept, "
        "the original kept as BAG.broken",
    )
    br.add_argument("bag")
    bm = bsub.add_parser("merge", help="merge bags into a new one in log-time order")
    bm.add_argument("output")
    bm.add_argument("inputs", nargs="+")
    bd = bsub.add_parser(
        "compare",
        help="whether two bags hold the same messages, topic by topic, byte by byte (exit status 1 if not)",
    )
    bd.add_argument("a")
    bd.add_argument("b")
    bd.add_argument("--topics", nargs="+", help="only these topics (default: all but wall-clock ones)")
    bd.add_argument("--namespace-a", default="", help="namespace stripped from A's topic names")
    bd.add_argument("--namespace-b", default="", help="namespace stripped from B's topic names")
    bd.add_argument("--log-times", action="store_true", help="compare the log times too")


def _campaign_parser(sub) -> None:
    """``campaign``: run, report, compare."""
    ca = sub.add_parser(
        "campaign", help="mission campaigns: N autonomous missions from a spec, a report, a comparison"
    )
    csub = ca.add_subparsers(dest="campaign_command", required=True)
    cr = csub.add_parser(
        "run", help="run the missions of SPEC not yet in DIR (resumes), then write the report"
    )
    cr.add_argument("spec", type=Path, help="campaign spec (YAML; docs/campaigns.md)")
    cr.add_argument(
        "--out", type=Path, required=True, help="results directory (missions.jsonl, report.json, report.png)"
    )
    cr.add_argument("--missions", type=int, default=None, help="the number of missions (default: the spec's)")
    cr.add_argument(
        "--jobs", type=int, default=None, help="local processes (default: all cores; 1 = in this process)"
    )
    cr.add_argument("--scheduler", default=None, help="run on a Dask distributed scheduler, tcp://HOST:PORT")
    cr.add_argument("--progress", action="store_true", help="progress bar even when stderr is not a terminal")
    cr.add_argument("--json", action="store_true")
    crp = csub.add_parser("report", help="the report of a campaign's results (report.json, report.png)")
    crp.add_argument("dir", type=Path)
    crp.add_argument("--json", action="store_true")
    ccmp = csub.add_parser("compare", help="does campaign B's success rate differ from A's beyond chance?")
    ccmp.add_argument("a", type=Path)
    ccmp.add_argument("b", type=Path)
    ccmp.add_argument("--alpha", type=float, default=0.05, help="significance level (default 0.05)")
    ccmp.add_argument("--json", action="store_true")


def _study_common(p: argparse.ArgumentParser, vehicle: bool = True) -> None:
    """The arguments every design study takes: the vehicle (with ``vehicle``), the terrain,
    the search's sizes (m), the run's limits and rules, where the trials run, the output."""
    if vehicle:
        p.add_argument("--vehicle", default="rocky3", help="vehicle preset or YAML file")
        p.add_argument(
            "--set", action="append", default=[], metavar="KEY=VALUE", help="override a vehicle parameter"
        )
        p.add_argument(
            "--gravity",
            type=float,
            default=None,
            help="gravity, m/s^2 (default the vehicle's: Mars 3.68)",
        )
        p.add_argument("--stops", type=float, default=None, help="bogie stops at -A and +A rad")
        _fault_arg(p)
    p.add_argument("--terrain", default=None, help="terrain preset or file with a main feature")
    p.add_argument("--soil", choices=("rock", "sand"), default=None)
    p.add_argument("--start", type=float, default=0.02, help="smallest feature size tried, m")
    p.add_argument("--stop", type=float, default=0.30, help="largest feature size tried, m")
    p.add_argument("--step", type=float, default=0.04, help="coarse grid step, m")
    p.add_argument("--resolution", type=float, default=0.01, help="the answer's resolution, m")
    p.add_argument("--max-time", type=float, default=150.0, help="simulated time limit per trial, s")
    p.add_argument(
        "--traction",
        choices=("optimal", "thesis"),
        default="optimal",
        help="the controller's traction split: equal traction ratio (default) or the thesis's Eq. 3.26",
    )
    p.add_argument(
        "--allow-interference",
        action="store_true",
        help="a pass may touch the terrain with the body or a link (the thesis's model had no body)",
    )
    p.add_argument("--jobs", type=int, default=None, help="local processes (default: all cores; 1 = serial)")
    p.add_argument("--scheduler", default=None, help="run on a Dask distributed scheduler, tcp://HOST:PORT")
    p.add_argument("--out", default=None, help="folder for the JSON/CSV/Markdown and the plots")
    p.add_argument("--progress", action="store_true", help="progress bar even when stderr is not a terminal")
    p.add_argument("--json", action="store_true", help="print the result as JSON (default: a short summary)")


def _study_parser(sub) -> None:
    """``study``: climb, crevasse, tip, fault, sweep, compare."""
    st = sub.add_parser("study", help="design studies: climb, crevasse, tip, sweep, compare")
    ssub = st.add_subparsers(dest="study_command", required=True)
    for name, helptext in (
        ("climb", "the highest feature the rover gets fully over"),
        ("crevasse", "the deepest (or widest) crevasse crossed"),
        ("tip", "the highest hill under one side crossed before tipping over"),
    ):
        p = ssub.add_parser(name, help=helptext)
        _study_common(p)
        if name == "crevasse":
            p.add_argument("--vary", choices=("depth", "width"), default="depth")
            p.add_argument("--depth", type=float, default=None, help="fixed depth when varying the width, m")
        if name == "tip":
            p.add_argument("--track", type=float, default=None, help="track width, m")
            p.add_argument(
                "--hold-yaw", action="store_true", help="hold the heading fixed, as the thesis did"
            )
    fs = ssub.add_parser("fault", help="a climb, crossing or tip study without and with each drive fault")
    _study_common(fs, vehicle=False)
    fs.add_argument("--vehicle", default="rocky3")
    fs.add_argument("--study", choices=("climb", "crevasse", "tip"), default="climb")
    fs.add_argument(
        "--faults",
        nargs="+",
        default=None,
        metavar="WHEEL.drive=FAULT",
        help="the faults compared, one at a time (default: each wheel free, then locked)",
    )
    sw = ssub.add_parser("sweep", help="a study over a grid of parameters (CSV and plots)")
    _study_common(sw, vehicle=False)
    sw.add_argument("--vehicle", default="rocky3")
    sw.add_argument("--study", choices=("climb", "crevasse", "tip"), default="climb")
    sw.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=V1,V2|START:STOP:STEP",
        help="a swept parameter (repeatable): a, b, d1, d2, e, r, w_t, track, m_B, m_w, g, k_w, stops, soil",
    )
    sw.add_argument("--hold-yaw", action="store_true")
    cp = ssub.add_parser(
        "compare", help="two designs over terrains I-VI on rock and sand (Markdown table and plots)"
    )
    _study_common(cp, vehicle=False)
    cp.add_argument("--vehicles", nargs=2, default=["rocky3", "chottiner_1992_recommended"])
    cp.add_argument("--terrains", nargs="+", default=None)
    cp.add_argument("--soils", nargs="+", choices=("rock", "sand"), default=["rock", "sand"])
