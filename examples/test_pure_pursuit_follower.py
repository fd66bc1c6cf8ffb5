"""The user's test of their controller against the simulator, with nothing but the fixtures
the rocker_bogie_sim package installs into pytest (ros_harness, rover_sim): drive around the
hill_ahead mound (a 0.3 m round hill between start and goal) to the goal, arrive, never tip.

Run it in your own project with ``python3 -m pytest examples/`` once the package is installed
(pip, or colcon build and ``source install/setup.bash``).
"""

import pytest
from std_msgs.msg import String

from pure_pursuit_follower import PurePursuitFollower

GOAL = (6.5, 2.5)  # hill_ahead's goal; the mound is at (4.0, 2.5), radius 0.8 m
AROUND_THE_HILL = [1.0, 2.5, 2.6, 2.5, 3.3, 1.4, 4.7, 1.4, 5.4, 2.5, *GOAL]


@pytest.mark.parametrize("mode", ["in_process", pytest.param("process", marks=pytest.mark.slow)])
def test_follower_drives_around_the_hill_to_the_goal(rover_sim, ros_harness, tmp_path, mode):
    sim = rover_sim("hill_ahead", "rocky3", mode=mode)
    sim.record_bag(tmp_path / "run")  # evidence: the failure report names the bag
    ros_harness.add(PurePursuitFollower(**sim.kw(path=AROUND_THE_HILL, speed=0.07)))

    sim.assert_reaches(GOAL, within=0.15, timeout=240.0)  # simulated seconds
    status = sim.wait_for_message(
        "follower/status", String, timeout=5.0, predicate=lambda m: m.data == "arrived"
    )
    assert status.data == "arrived"
    sim.assert_no_event("tipped")
    sim.assert_no_event("stalled")
    sim.assert_stays_within(roll=0.1, pitch=0.1)  # around the hill, not over it (that pitches 0.49 rad)
    assert abs(sim.pose.y - GOAL[1]) < 0.15
