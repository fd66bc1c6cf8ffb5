"""Build the package with colcon and run an installed executable exactly as ``ros2 run`` does:
``source install/setup.sh`` then ``install/rocker_bogie_sim/lib/rocker_bogie_sim/<exe>``."""

import json
import os
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def ros2_run(ws: Path, exe: str, *args: str) -> subprocess.CompletedProcess:
    cmd = f". install/setup.sh && install/rocker_bogie_sim/lib/rocker_bogie_sim/{exe} " + " ".join(args)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    return subprocess.run(["bash", "-c", cmd], cwd=ws, capture_output=True, text=True, timeout=120, env=env)


def test_install_tree_layout(install_tree):
    share = install_tree / "install" / "rocker_bogie_sim" / "share" / "rocker_bogie_sim"
    assert (share / "package.xml").is_file()
    assert (share / "config" / "vehicles" / "rocky3.yaml").is_file()
    assert (share / "config" / "terrains" / "terrain_I.yaml").is_file()
    assert (share / "config" / "rviz" / "rocker_bogie.rviz").is_file()
    assert (share / "config" / "foxglove" / "rocker_bogie.json").is_file()
    assert (
        install_tree
        / "install"
        / "share"
        / "ament_index"
        / "resource_index"
        / "packages"
        / "rocker_bogie_sim"
    ).exists() or (
        install_tree
        / "install"
        / "rocker_bogie_sim"
        / "share"
        / "ament_index"
        / "resource_index"
        / "packages"
        / "rocker_bogie_sim"
    ).exists()


def test_installed_executable_runs_from_the_install_tree(install_tree):
    info = ros2_run(install_tree, "rocker_bogie", "info", "--json")
    assert info.returncode == 0, info.stderr
    rep = json.loads(info.stdout)
    install = str((install_tree / "install").resolve())
    assert rep["package"].startswith(install), rep  # the installed copy, not the checkout
    assert rep["share"].startswith(install), rep
    out = ros2_run(
        install_tree,
        "rocker_bogie",
        "place",
        "--vehicle",
        "rocky3",
        "--terrain",
        "flat",
        "--x",
        "1.5",
        "--y",
        "1.5",
        "--yaw",
        "0",
        "--json",
    )
    assert out.returncode == 0, out.stderr
    place = json.loads(out.stdout)
    assert place["body"]["z"] == pytest.approx(0.1524)
    assert sum(w["normal_force"] for w in place["wheels"].values()) == pytest.approx(
        place["weight"], rel=5e-3
    )


def test_the_installed_live_view_starts_and_refuses_a_bad_allow_list(install_tree):
    exe = install_tree / "install" / "rocker_bogie_sim" / "lib" / "rocker_bogie_sim" / "live_view"
    assert exe.is_file()
    out = ros2_run(install_tree, "live_view", "--ros-args", "-p", "'client_topics:=[odom]'")
    assert out.returncode == 2, out.stderr
    assert "client_topics entry 'odom': not a topic a user sends; allowed: cmd_vel" in out.stderr
