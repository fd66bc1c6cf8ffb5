"""Test your own rover software against this simulator in pytest.

Installing the package registers a pytest plugin (entry point ``pytest11``,
``rocker_bogie_sim.testing.plugin``) with three fixtures:

* ``ros_domain`` (session): a free ROS_DOMAIN_ID from ros-jazzy-domain-coordinator, with
  ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` for the test process and its children;
* ``ros_harness``: a RosHarness - rclpy context, executor and a namespace of the test's own,
  torn down at the end of the test;
* ``rover_sim``: a factory, ``rover_sim(terrain, vehicle, mode=..., start=..., ...)``, that
  starts the simulator in that namespace and returns a RoverSim: ``advance(seconds)``,
  ``pose``, ``joint_states``, ``events``, ``telemetry``, ``wait_for_message``,
  ``assert_reaches``, ``assert_no_event``, ``assert_stays_within``, ``record_bag``.

Everything here is importable for use without the fixtures; names load on first use, so
importing the plugin costs a pytest session that uses none of it nothing (no rclpy).
"""

from __future__ import annotations

import importlib

__all__ = [
    "RosHarness",
    "MessageLog",
    "RoverSim",
    "InProcessRoverSim",
    "ProcessRoverSim",
    "RoverPose",
    "JointReading",
    "start_rover_sim",
    "MODES",
    "EVENT_NAMES",
    "HarnessError",
    "WaitTimeout",
    "reserved_domain",
    "LOCALHOST_ENV",
    "node_executable",
    "NodeProcess",
    "spdp_locators",
    "process_sockets",
    "host_addresses",
    "is_local",
    "multicast_ports",
    "Locator",
    "Socket",
]

_WHERE = {
    "RosHarness": "harness",
    "MessageLog": "harness",
    "RoverSim": "rover",
    "InProcessRoverSim": "rover",
    "ProcessRoverSim": "rover",
    "RoverPose": "rover",
    "JointReading": "rover",
    "start_rover_sim": "rover",
    "MODES": "rover",
    "EVENT_NAMES": "rover",
    "HarnessError": "errors",
    "WaitTimeout": "errors",
    "reserved_domain": "domain",
    "LOCALHOST_ENV": "domain",
    "node_executable": "process",
    "NodeProcess": "process",
    "spdp_locators": "network",
    "process_sockets": "network",
    "host_addresses": "network",
    "is_local": "network",
    "multicast_ports": "network",
    "Locator": "network",
    "Socket": "network",
}


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
