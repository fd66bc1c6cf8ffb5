"""pytest plugin: the ``ros_domain``, ``ros_harness`` and ``rover_sim`` fixtures.

Registered through the ``pytest11`` entry point, so any project whose environment has this
package installed (pip, or a colcon install tree that is sourced) gets the fixtures; disable
it with ``-p no:rocker_bogie_sim``. Nothing here is autouse and nothing imports rclpy until a
test asks for a fixture.

    def test_my_controller(rover_sim, ros_harness):
        sim = rover_sim("hill_ahead", "rocky3")                 # mode="process" for a child process
        ros_harness.add(MyController(**sim.kw(goal_x=6.5)))     # your node, in the test's namespace
        sim.assert_reaches((6.5, 2.5), within=0.15, timeout=200.0)   # simulated seconds
        sim.assert_no_event("tipped")

When a test that used ``rover_sim`` fails, its report gets a section ``rover_sim`` with the
simulator's state and the bags it recorded.
"""

from __future__ import annotations

import pytest

_SIMS = pytest.StashKey[list]()


@pytest.fixture(scope="session")
def ros_domain() -> int:
    """A free ROS_DOMAIN_ID for the session (ros-jazzy-domain-coordinator), exported with
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST to this process and every child it starts."""
    from .domain import reserved_domain

    with reserved_domain() as did:
        yield did


@pytest.fixture
def ros_harness(ros_domain):
    """A RosHarness for the test: its own rclpy context on ``ros_domain``, a
    SingleThreadedExecutor and a unique namespace; every node added is destroyed after it."""
    from .harness import RosHarness

    h = RosHarness(ros_domain)
    try:
        yield h
    finally:
        h.close()


@pytest.fixture
def rover_sim(ros_harness, request, tmp_path):
    """A factory: ``rover_sim(terrain="hill_ahead", vehicle="rocky3", *, mode="in_process",
    start=None, soil=None, terrain_height=None, real_time_factor=None, params=None)`` starts
    the simulator in the test's namespace and returns a RoverSim (see
    ``rocker_bogie_sim.testing.rover``). One open simulator per test at a time; each is
    closed after the test (a process is killed for sure). To run one test in both modes,
    parametrize it: ``@pytest.mark.parametrize("mode", MODES)`` and ``rover_sim(..., mode=mode)``."""
    from .errors import HarnessError
    from .rover import start_rover_sim

    sims = request.node.stash.setdefault(_SIMS, [])

    def start(terrain="hill_ahead", vehicle="rocky3", **kw):
        if any(not s.closed for s in sims):
            raise HarnessError(
                "rover_sim: a simulator is already open in this test's namespace; close() it first"
            )
        kw.setdefault("log_dir", tmp_path)
        sim = start_rover_sim(ros_harness, terrain, vehicle, **kw)
        sims.append(sim)
        return sim

    try:
        yield start
    finally:
        for sim in sims:
            sim.close()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    sims = item.stash.get(_SIMS, None)
    if not sims or not report.failed:
        return
    lines = []
    for sim in sims:
        try:
            lines.append(sim.describe())
        except Exception as exc:  # pragma: no cover - a report must never raise
            lines.append(f"rover_sim: state unavailable ({exc})")
        lines += [f"  bag: {b}" for b in sim.bags]
        if getattr(sim, "log", None):
            lines.append(f"  simulator output: {sim.log}")
    report.sections.append(("rover_sim", "\n".join(lines)))
