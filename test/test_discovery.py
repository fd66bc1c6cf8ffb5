"""The quick-discovery profile (rocker_bogie_sim/ros/discovery.py): when it is used, what it
sets, and that a participant made with it goes on announcing itself after Fast DDS's own
initial burst has ended, when the nodes a mission starts come up."""

from __future__ import annotations

import os
import select
import socket
import struct
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest

from rocker_bogie_sim.ros.discovery import (
    FAST_DDS_RMWS,
    USER_PROFILE_VARIABLES,
    quick_discovery_profile,
    use_quick_discovery,
)
from rocker_bogie_sim.testing.network import SO_TIMESTAMPNS, parse_spdp, spdp_socket

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_profile_is_set_only_where_the_user_configures_nothing(tmp_path):
    env: dict[str, str] = {}
    assert use_quick_discovery(env, cwd=tmp_path) == quick_discovery_profile()
    assert env == {"FASTRTPS_DEFAULT_PROFILES_FILE": str(quick_discovery_profile())}
    for name, value in [
        ("FASTRTPS_DEFAULT_PROFILES_FILE", "/etc/mine.xml"),
        ("FASTDDS_DEFAULT_PROFILES_FILE", "/etc/mine.xml"),
        ("SKIP_DEFAULT_XML_FILE", "1"),
        ("RMW_IMPLEMENTATION", "rmw_cyclonedds_cpp"),
    ]:
        env = {name: value}
        assert use_quick_discovery(env, cwd=tmp_path) is None
        assert env == {name: value}  # left alone
    for rmw in ("rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp", ""):
        assert use_quick_discovery({"RMW_IMPLEMENTATION": rmw}, cwd=tmp_path) is not None
    (tmp_path / "DEFAULT_FASTRTPS_PROFILES.xml").write_text("<profiles/>")
    env = {}
    assert use_quick_discovery(env, cwd=tmp_path) is None and env == {}


def test_the_profile_changes_only_the_initial_announcements():
    """One default participant profile whose only setting is the initial announcements: every
    0.1 s for 10 s (nothing on transports or peers, which LOCALHOST discovery decides)."""
    root = ET.parse(quick_discovery_profile()).getroot()
    (part,) = root.findall("f:participant", NS)
    assert part.get("is_default_profile") == "true"
    leaves = [e.tag.split("}")[1] for e in part.iter() if len(e) == 0]
    assert leaves == ["count", "sec", "nanosec"]
    ann = part.find("f:rtps/f:builtin/f:discovery_config/f:initialAnnouncements", NS)
    count = int(ann.find("f:count", NS).text)
    period = int(ann.find("f:period/f:sec", NS).text) + int(ann.find("f:period/f:nanosec", NS).text) * 1e-9
    assert (count, period) == (100, 0.1)


def _arrival(sock: socket.socket) -> tuple[bytes, float]:
    """One datagram and the time the kernel received it (s, CLOCK_REALTIME): a test process held
    up on a busy machine reads late, but the stamps stay those of the arrivals."""
    data, anc, _, _ = sock.recvmsg(65536, socket.CMSG_SPACE(16))
    for level, kind, raw in anc:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
            sec, nsec = struct.unpack("qq", raw[:16])
            return data, sec + nsec * 1e-9
    raise AssertionError("no kernel receive time on the datagram")


def _announcements(domain: int, env: dict[str, str], window: tuple[float, float]) -> int:
    """SPDP announcements heard on 127.0.0.1 from a fresh participant in a child process, from
    ``window[0]`` to ``window[1]`` seconds after its first (kernel receive times)."""
    sock = spdp_socket(domain, timestamps=True)
    child = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import rclpy, time\nrclpy.init()\nn = rclpy.create_node('announcer')\ntime.sleep(30)",
        ],
        env=env,
    )
    mine = (child.pid & 0xFFFF).to_bytes(2, "little").hex()  # Fast DDS: GUID prefix bytes 4-5
    try:
        first, heard = None, 0
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            ready, _, _ = select.select([sock], [], [], 0.05)
            if not ready:
                if first is not None and time.time() - first > window[1] + 0.5:
                    break  # everything sent in the window has arrived
                continue
            data, at = _arrival(sock)
            got = parse_spdp(data)
            if got is None or got[0][8:12] != mine:  # another participant of the domain
                continue
            if first is None:
                first = at
            elif at - first > window[1]:
                break  # the datagrams come in order: the window is all read
            elif at - first >= window[0]:
                heard += 1
        assert first is not None, "the child's participant was never heard"
        return heard
    finally:
        child.kill()
        child.wait()
        sock.close()


@pytest.mark.slow
@pytest.mark.skipif(
    os.environ.get("RMW_IMPLEMENTATION", "") not in FAST_DDS_RMWS, reason="the profile is Fast DDS's"
)
def test_a_participant_with_the_profile_still_announces_when_nodes_come_up(ros_domain):
    """From 1 s to 2.5 s after its first announcement (when the nodes a mission starts come up)
    a participant with the profile announces itself about 15 times; with Fast DDS's own timing
    (5 announcements in 0.5 s, then every 3 s) not once, so a node started then waits for it."""
    env = {k: v for k, v in os.environ.items() if k not in USER_PROFILE_VARIABLES}
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(ros_domain))
    assert _announcements(ros_domain, env, (1.0, 2.5)) == 0
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(quick_discovery_profile())
    assert _announcements(ros_domain, env, (1.0, 2.5)) >= 8
