"""The numpy model knows nothing of ROS: no rclpy, message, rosidl or bag import below model/."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import rocker_bogie_sim.model as model

FORBIDDEN_PREFIXES = (
    "rclpy",
    "rosidl",
    "rosbags",
    "mcap",
    "builtin_interfaces",
    "rosgraph_msgs",
    "ament_index",
)


def _imports(path: Path):
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def test_model_sources_import_no_ros():
    files = sorted(Path(model.__file__).parent.rglob("*.py"))
    assert len(files) >= 6
    offenders = []
    for f in files:
        for name in _imports(f):
            top = name.split(".")[0]
            if top.startswith(FORBIDDEN_PREFIXES) or top.endswith("_msgs") or top.endswith("_srvs"):
                offenders.append(f"{f.name}: {name}")
    assert offenders == []


@pytest.mark.slow
def test_importing_model_loads_no_ros_module():
    code = (
        "import sys, rocker_bogie_sim.model.kinematics, rocker_bogie_sim.model.terrain, "
        "rocker_bogie_sim.model.contact, rocker_bogie_sim.model.mass, rocker_bogie_sim.cli\n"
        "bad = [m for m in sys.modules "
        "if m.split('.')[0] in ('rclpy', 'rosbags', 'mcap') or m.endswith('_msgs')]\n"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_bag_io_imports_no_rclpy():
    """bags/ is apart from ROS: rosbags and mcap, never rclpy or generated message modules."""
    import rocker_bogie_sim.bags as bags

    offenders = []
    for f in sorted(Path(bags.__file__).parent.rglob("*.py")):
        for name in _imports(f):
            top = name.split(".")[0]
            if top.startswith(("rclpy", "rosidl")) or top.endswith("_msgs") or top.endswith("_srvs"):
                offenders.append(f"{f.name}: {name}")
    assert offenders == []
