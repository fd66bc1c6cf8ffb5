"""Test-session set-up that no one can forget: DDS on loopback, a ROS domain of our own.

Every process a test starts inherits these variables. The domain id comes from
ros-jazzy-domain-coordinator, which hands each concurrent test run on this machine a free id;
the fixtures (``ros_domain``, ``ros_harness``, ``rover_sim``) are the package's own pytest
plugin, rocker_bogie_sim.testing, the one its users get.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)


def _pin_kernel_cache() -> None:
    """Every process the tests start finds the compiled kernels where this one does: pytester
    gives its child a HOME of its own, whose empty cache would compile the model again (two
    minutes on two cores)."""
    from rocker_bogie_sim.model.jit import cache_root

    os.environ.setdefault("ROCKER_BOGIE_CACHE_DIR", str(cache_root()))


_pin_kernel_cache()

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session", autouse=True)
def ros_domain_id(ros_domain):
    """Every test holds the session's domain (the plugin's ``ros_domain``), also those that only
    start processes."""
    return ros_domain


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def venv_bin() -> Path:
    return Path(sys.executable).parent


# -- pub/sub harness: the one users get (rocker_bogie_sim.testing, the pytest11 plugin) --------------


@pytest.fixture
def harness(ros_harness):
    """The plugin's ``ros_harness`` under the name this suite's tests use."""
    return ros_harness


@pytest.fixture(scope="session")
def install_tree(tmp_path_factory, worker_id):
    """The package built by colcon into a temporary workspace (from a copy of the sources);
    under pytest-xdist (``worker_id`` is its fixture) once for all workers of the session (a
    file lock in the session's shared temporary folder), not once per worker."""
    if worker_id == "master":
        return _build_install_tree(tmp_path_factory.mktemp("colcon_ws"))
    from filelock import FileLock

    shared = tmp_path_factory.getbasetemp().parent  # the session's, above every worker's
    ws = shared / "colcon_ws"
    with FileLock(str(shared / "colcon_ws.lock")):
        if not (ws / "install" / "setup.sh").is_file():
            _build_install_tree(ws)
    return ws


def _build_install_tree(ws: Path) -> Path:
    """What the README says for a full ROS 2 install: the package and its message package,
    ``colcon build --paths src/rocker_bogie_sim src/rocker_bogie_sim/interfaces/rocker_bogie_sim_msgs``
    (with the venv's ament and rosidl on the prefix paths)."""
    import shutil
    import subprocess

    bin_ = Path(sys.executable).parent
    assert (bin_ / "colcon").exists(), "colcon-core is in requirements.txt"
    src = ws / "src" / "rocker_bogie_sim"
    shutil.copytree(
        REPO,
        src,
        ignore=shutil.ignore_patterns(
            ".venv", ".git", "build", "install", "log", "__pycache__", "*.egg-info", ".pytest_cache"
        ),
    )
    venv = bin_.parent
    env = dict(
        os.environ,
        PATH=f"{bin_}{os.pathsep}{os.environ['PATH']}",
        AMENT_PREFIX_PATH=str(venv),
        CMAKE_PREFIX_PATH=str(venv),
    )
    env.pop("PYTHONPATH", None)
    out = subprocess.run(
        [
            str(bin_ / "colcon"),
            "build",
            "--paths",
            "src/rocker_bogie_sim",
            "src/rocker_bogie_sim/interfaces/rocker_bogie_sim_msgs",
            "--cmake-args",
            "-DBUILD_TESTING=OFF",
            f"-DPython3_EXECUTABLE={bin_ / 'python'}",
        ],
        cwd=ws,
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return ws
