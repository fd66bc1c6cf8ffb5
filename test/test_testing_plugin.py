"""The pytest plugin as a user's project meets it: registered by installing the package (the
``pytest11`` entry point, in the venv and in a colcon install tree), light to load, and a
failing test's output naming what was awaited, what was seen and the evidence."""

import importlib.metadata
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def test_the_plugin_is_the_packages_pytest11_entry_point():
    eps = [ep for ep in importlib.metadata.entry_points(group="pytest11") if ep.name == "rocker_bogie_sim"]
    assert [ep.value for ep in eps] == ["rocker_bogie_sim.testing.plugin"]


@pytest.mark.slow
def test_loading_the_plugin_imports_no_rclpy():
    """Every pytest session in an environment with the package loads the plugin: it must cost
    the ones that never use it nothing (rclpy and messages load when a fixture is asked for)."""
    code = (
        "import sys, rocker_bogie_sim.testing.plugin, rocker_bogie_sim.testing.domain\n"
        "print(','.join(m for m in sys.modules if m.split('.')[0] == 'rclpy' or m.endswith('_msgs')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


USER_TESTS = """
import os, subprocess, sys
import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from std_msgs.msg import String


def test_fixtures_are_there(rover_sim, ros_harness, ros_domain):
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    code = "import os; print(os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'], os.environ['ROS_DOMAIN_ID'])"
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert child.stdout.split() == ["LOCALHOST", str(ros_domain)]
    sim = rover_sim("flat", start=(1.5, 2.5))
    node = ros_harness.node("mine")
    pub = node.create_publisher(Twist, "cmd_vel", 5)
    cmd = Twist()
    cmd.linear.x = 0.05
    node.create_subscription(Odometry, "odom", lambda m: pub.publish(cmd), 10)
    sim.advance(5.0)
    assert sim.pose.x > 1.6


def test_waits_for_a_silent_node(rover_sim, ros_harness, tmp_path):
    sim = rover_sim("flat", start=(1.5, 2.5))
    sim.record_bag(tmp_path / "evidence")
    ros_harness.node("my_monitor").create_publisher(String, "monitor/alarm", 5)
    sim.wait_for_message("monitor/alarm", String, timeout=3.0)


def test_asks_for_an_unknown_terrain(rover_sim):
    rover_sim("hill_behind")
"""


@pytest.mark.slow
def test_a_users_project_gets_the_fixtures_and_clear_failures(pytester):
    pytester.makepyfile(test_user=USER_TESTS)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-ra")
    result.assert_outcomes(passed=1, failed=2)
    out = result.stdout.str()
    result.stdout.fnmatch_lines(
        [
            (
                "*WaitTimeout: waited 3 s of simulated time (t = 0.00 -> 3.00 s) "
                "for a message on /t*/monitor/alarm (std_msgs/msg/String): no message arrived; "
                "publishers of /t*/monitor/alarm: /t*/my_monitor*"
            ),
            (
                "*HarnessError: rover_sim terrain = 'hill_behind': unknown terrain 'hill_behind': "
                "not a preset (*hill_ahead*)*"
            ),
        ]
    )
    # the failing test's report: the simulator's state and the bag it recorded
    section = out[out.index("- rover_sim -") :]
    assert "rover_sim in_process on flat (rocky3)" in section and "t = 3.00 s" in section
    assert "bag: " in section and "evidence" in section


@pytest.mark.slow
def test_the_example_runs_from_a_colcon_install_tree(install_tree, tmp_path):
    """A full ROS 2 install: colcon-built, ``source install/setup.sh``, then pytest on the
    installed example; the plugin comes from the install tree's egg-info, the simulator of
    mode='process' from install/lib/rocker_bogie_sim (what ``ros2 run`` runs)."""
    install = (install_tree / "install").resolve()
    examples = install / "rocker_bogie_sim" / "share" / "rocker_bogie_sim" / "examples"
    assert (examples / "test_pure_pursuit_follower.py").is_file()
    egg = sorted(install.glob("rocker_bogie_sim/lib/python3*/site-packages/rocker_bogie_sim-*.egg-info"))
    assert (
        egg
        and "rocker_bogie_sim = rocker_bogie_sim.testing.plugin" in (egg[0] / "entry_points.txt").read_text()
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    script = (
        f". {install}/setup.sh && exec {sys.executable} -m pytest -p no:cacheprovider --trace-config -q "
        f"-o addopts= --basetemp {tmp_path / 'run'} -k 'not in_process' {examples}"
    )
    out = subprocess.run(
        ["bash", "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=600, env=env
    )
    assert out.returncode == 0, out.stdout[-5000:] + out.stderr[-3000:]
    assert "1 passed" in out.stdout  # mode='process' (in process is the venv run's too)
    plugin_lines = [ln for ln in out.stdout.splitlines() if "rocker_bogie_sim.testing.plugin" in ln]
    assert plugin_lines and all(str(install) in ln for ln in plugin_lines), plugin_lines
    logs = sorted((tmp_path / "run").rglob("simulator_*.log"))
    assert len(logs) == 1  # the process-mode run
    assert (
        logs[0]
        .read_text()
        .startswith(f"$ {install}/rocker_bogie_sim/lib/rocker_bogie_sim/simulator --ros-args")
    )
