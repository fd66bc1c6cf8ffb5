"""The URDF generated from the vehicle parameters: it parses, its tree and joints are the ones
joint_states names, and chaining its joint origins and axes at the joint angles puts every
pivot and wheel centre where the model's forward kinematics does (1e-9 m)."""

import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from rocker_bogie_sim.model.kinematics import Configuration, forward_kinematics
from rocker_bogie_sim.model.mass import mass_properties
from rocker_bogie_sim.model.params import WHEEL_NAMES, load_vehicle
from rocker_bogie_sim.ros.urdf import JOINT_NAMES, link_poses, robot_joints, robot_urdf

BIN = Path(sys.executable).parent


def parse(xml: str):
    root = ET.fromstring(xml)
    links = {k.get("name"): k for k in root.findall("link")}
    joints = {j.get("name"): j for j in root.findall("joint")}
    return root, links, joints


def _vec(el, attr, default="0 0 0"):
    return np.array(
        [float(v) for v in (el.get(attr) if el is not None and el.get(attr) else default).split()]
    )


def _rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _about(axis, angle):
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def chain_from_xml(xml: str, q: dict) -> dict:
    """Every link's (R, p) in base_link, from the XML alone: origin (xyz, rpy), then the rotation
    about the joint axis by the joint angle (URDF semantics; mimic joints follow their leader)."""
    _, links, joints = parse(xml)
    child_of = {j.find("child").get("link"): j for j in joints.values()}
    poses = {}

    def pose(link):
        if link in poses:
            return poses[link]
        j = child_of.get(link)
        if j is None:
            poses[link] = (np.eye(3), np.zeros(3))
            return poses[link]
        Rp, pp = pose(j.find("parent").get("link"))
        o = j.find("origin")
        Ro, po = _rpy(*_vec(o, "rpy")), _vec(o, "xyz")
        mimic = j.find("mimic")
        angle = (
            q[mimic.get("joint")] * float(mimic.get("multiplier", "1")) + float(mimic.get("offset", "0"))
            if mimic is not None
            else q.get(j.get("name"), 0.0)  # fixed joints have no angle
        )
        R = Ro @ _about(_vec(j.find("axis"), "xyz", "1 0 0"), angle) if j.get("type") != "fixed" else Ro
        poses[link] = (Rp @ R, pp + Rp @ po)
        return poses[link]

    for name in links:
        pose(name)
    return poses


POSES = [  # x, y, z, yaw, roll, pitch, rocker, bogie_left, bogie_right, steering (6)
    dict(),
    dict(x=1.2, y=-0.4, z=0.3, yaw=0.7, roll=0.12, pitch=-0.2, rocker=0.15, bogie_left=-0.2, bogie_right=0.3),
    dict(
        x=-3.0,
        y=2.0,
        z=-0.1,
        yaw=-2.5,
        roll=-0.3,
        pitch=0.35,
        rocker=-0.4,
        bogie_left=0.45,
        bogie_right=-0.1,
        steering=[0.3, 0.0, -0.25, 0.4, 0.05, -0.6],
    ),
    dict(
        yaw=3.1,
        pitch=1.0,
        rocker=-1.2,
        bogie_left=0.5,
        bogie_right=-0.5,
        steering=[1.5, -1.5, 0.2, -0.2, 1.0, -1.0],
    ),
]


def model_joint_angles(cfg: Configuration, spin=None) -> dict:
    q = dict(zip(["rocker_left", "rocker_right", "bogie_left", "bogie_right"], cfg.joints().tolist()))
    for k, w in enumerate(WHEEL_NAMES):
        q[f"{w}_steering"] = float(cfg.steering[k])
        q[f"{w}_wheel"] = 0.0 if spin is None else float(spin[k])
    return q


@pytest.mark.parametrize("vehicle", ["rocky3", "rocky3_prototype", "chottiner_1992_recommended"])
def test_urdf_parses_with_the_joint_states_names_axes_and_limits(vehicle):
    v = load_vehicle(vehicle)
    root, links, joints = parse(robot_urdf(v))
    assert root.tag == "robot" and root.get("name") == v.name
    from rocker_bogie_sim.ros.conversions import JOINT_NAMES as PUBLISHED

    fixed = {n: j for n, j in joints.items() if j.get("type") == "fixed"}
    moving = {n: j for n, j in joints.items() if n not in fixed}
    assert list(moving) == list(PUBLISHED) == list(JOINT_NAMES)
    # the sensor mounts: fixed on base_link, the camera at its mast pitched down by camera_tilt
    assert {n: (j.find("parent").get("link"), j.find("child").get("link")) for n, j in fixed.items()} == {
        "imu_joint": ("base_link", "imu_link"),
        "camera_joint": ("base_link", "camera_link"),
    }
    cam = fixed["camera_joint"].find("origin")
    assert _vec(cam, "xyz").tolist() == [v.mast_x, 0.0, v.mast_height]
    assert _vec(cam, "rpy").tolist() == [0.0, v.camera_tilt, 0.0]
    # one tree rooted at base_link: every link but the root is the child of exactly one joint
    children = [j.find("child").get("link") for j in joints.values()]
    assert sorted(children) == sorted(set(links) - {"base_link"}) and len(set(children)) == len(children)
    assert all(j.find("parent").get("link") in links for j in joints.values())
    for name, j in moving.items():
        axis = _vec(j.find("axis"), "xyz").tolist()
        assert axis == ([0.0, 0.0, 1.0] if name.endswith("_steering") else [0.0, 1.0, 0.0]), name
        assert j.find("child").get("link") == name  # each frame is named as its joint
        assert j.get("type") == ("continuous" if name.endswith("_wheel") else "revolute")
    for side in ("left", "right"):
        lim = joints[f"bogie_{side}"].find("limit")
        assert (float(lim.get("lower")), float(lim.get("upper"))) == (v.stop_min, v.stop_max)
    mimic = joints["rocker_right"].find("mimic")
    assert mimic.get("joint") == "rocker_left" and float(mimic.get("multiplier")) == -1.0  # the differential
    assert joints["rear_left_steering"].find("parent").get("link") == "rocker_left"
    assert joints["front_right_steering"].find("parent").get("link") == "bogie_right"
    for w in WHEEL_NAMES:
        cyl = links[f"{w}_wheel"].find("visual/geometry/cylinder")
        assert (float(cyl.get("radius")), float(cyl.get("length"))) == (v.r, v.w_t)
        assert _vec(links[f"{w}_wheel"].find("visual/origin"), "rpy").tolist() == [
            math.pi / 2,
            0.0,
            0.0,
        ]  # along y
    box = links["base_link"].find("visual/geometry/box")
    assert _vec(box, "size").tolist() == [v.body_length, v.body_width, v.body_height]
    m = mass_properties(v)
    urdf_mass = sum(
        float(k.find("inertial/mass").get("value")) for k in links.values() if k.find("inertial") is not None
    )
    assert urdf_mass == pytest.approx(m.total, rel=1e-12)  # the mass model's, wheels inside their links


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("vehicle", ["rocky3", "chottiner_1992_recommended"])
def test_urdf_chain_equals_the_forward_kinematics(vehicle, pose):
    v = load_vehicle(vehicle)
    cfg = Configuration.make(**pose)
    kin = forward_kinematics(v, cfg)
    base_R, base_p = kin.body_frame, kin.position  # base_link: the centroid, orientation L Ry(pitch)
    poses = chain_from_xml(robot_urdf(v), model_joint_angles(cfg, spin=[0.3, -1, 2, 0, 5, -4]))

    def world(link):
        R, p = poses[link]
        return base_R @ R, base_p + base_R @ p

    for k, w in enumerate(WHEEL_NAMES):
        assert np.abs(world(f"{w}_wheel")[1] - kin.wheel_centres[k]).max() < 1e-9, w
        assert np.abs(world(f"{w}_steering")[1] - kin.wheel_centres[k]).max() < 1e-9, w
    r_abs, b_abs = cfg.rocker_absolute(), cfg.bogie_absolute()
    L = kin.level_frame
    for s, side in enumerate(("left", "right")):
        R, p = world(f"rocker_{side}")
        assert np.abs(p - kin.rocker_pivots[s]).max() < 1e-9
        assert np.abs(R - L @ _about([0, 1, 0], r_abs[s])).max() < 1e-12  # level-frame angle pitch +/- rocker
        R, p = world(f"bogie_{side}")
        assert np.abs(p - kin.bogie_pivots[s]).max() < 1e-9
        assert np.abs(R - L @ _about([0, 1, 0], b_abs[s])).max() < 1e-12
    # wheel axles (the wheel link's y): the model's wherever the wheel is not steered
    for k, w in enumerate(WHEEL_NAMES):
        if cfg.steering[k] == 0.0:
            assert np.abs(world(f"{w}_wheel")[0][:, 1] - kin.wheel_axle[k]).max() < 1e-12


def test_steered_axle_differs_from_the_model_only_by_the_links_pitch():
    """The documented difference: steering about the link's z instead of the level frame's."""
    v = load_vehicle("rocky3")
    steer = [0.4] * 6
    level = Configuration.make(yaw=0.3, roll=0.1, steering=steer)  # links level: the same axles
    tilted = Configuration.make(yaw=0.3, roll=0.1, pitch=0.2, rocker=0.1, bogie_left=-0.1, steering=steer)
    for cfg, same in ((level, True), (tilted, False)):
        kin = forward_kinematics(v, cfg)
        poses = chain_from_xml(robot_urdf(v), model_joint_angles(cfg))
        axles = np.array([(kin.body_frame @ poses[f"{w}_wheel"][0])[:, 1] for w in WHEEL_NAMES])
        err = np.abs(axles - kin.wheel_axle).max()
        assert (err < 1e-12) == same
        assert err <= math.sin(0.4) * math.sin(0.3) + 1e-12  # bounded by sin|delta| sin|link pitch|


def test_link_poses_helper_matches_the_xml():
    v = load_vehicle("rocky3")
    cfg = Configuration.make(**POSES[2])
    q = model_joint_angles(cfg, spin=np.arange(6.0))
    a, b = link_poses(robot_joints(v), q), chain_from_xml(robot_urdf(v), q)
    assert set(a) == set(b) - {"imu_link", "camera_link"}  # the moving joints' links
    for k in a:
        assert np.abs(a[k][0] - b[k][0]).max() < 1e-12 and np.abs(a[k][1] - b[k][1]).max() < 1e-12


def test_urdf_follows_the_parameters():
    v = load_vehicle("rocky3", {"track": 0.5, "r": 0.07})
    _, links, joints = parse(robot_urdf(v))
    assert _vec(joints["rocker_right"].find("origin"), "xyz").tolist() == [0.0, -0.25, 0.0]
    assert float(links["front_left_wheel"].find("visual/geometry/cylinder").get("radius")) == 0.07


@pytest.mark.slow
def test_cli_prints_the_urdf():
    out = subprocess.run(
        [str(BIN / "rocker_bogie"), "urdf", "--vehicle", "rocky3_prototype"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout == robot_urdf(load_vehicle("rocky3_prototype"))
    bad = subprocess.run(
        [str(BIN / "rocker_bogie"), "urdf", "--vehicle", "rocky3", "--set", "r=-1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "r" in bad.stderr and bad.stdout == ""


@pytest.mark.slow
def test_cli_renders_the_urdf_on_the_terrain(tmp_path):
    png = tmp_path / "rover.png"
    out = subprocess.run(
        [
            str(BIN / "rocker_bogie"),
            "urdf",
            "--render",
            str(png),
            "--terrain",
            "terrain_I",
            "--x",
            "2.6",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    rep = json.loads(out.stdout)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert rep["pose"]["x"] == 2.6 and set(rep["joints"]) == set(JOINT_NAMES)
    assert rep["joints"]["rocker_right"] == -rep["joints"]["rocker_left"]


@pytest.mark.slow
def test_urdf_generation_needs_no_ros():
    code = (
        "import sys; from rocker_bogie_sim.ros.urdf import robot_urdf; "
        "from rocker_bogie_sim.model.params import load_vehicle; robot_urdf(load_vehicle('rocky3')); "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'std_msgs', 'geometry_msgs')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
