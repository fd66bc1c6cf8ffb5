"""Test runs using the fixtures stay apart, and on this machine: two pytest processes at once
get different domains and never see each other's rover; no DDS participant of a test asks to
be reached at an address that is not this host's, and none uses multicast."""

import json
import os
import select
import socket
import struct
import subprocess
import sys
import time

import pytest

from rocker_bogie_sim.ros.discovery import (
    QUICK_DISCOVERY_VARIABLE,
    quick_discovery_profile,
    use_quick_discovery,
)
from rocker_bogie_sim.testing import RosHarness
from rocker_bogie_sim.testing.network import (
    Locator,
    host_addresses,
    is_local,
    multicast_ports,
    parse_spdp,
    process_sockets,
    spdp_locators,
)

pytestmark = pytest.mark.slow

CHILD_TEST = r"""
import json, os, time
from pathlib import Path


def test_sees_only_its_own_rover(rover_sim, ros_harness):
    sim = rover_sim("flat", start=(1.5, 2.5), mode=os.environ["CHILD_MODE"])
    box = Path(os.environ["ISOLATION_BOX"])
    me = os.getpid()
    ready = json.dumps({"namespace": sim.namespace, "domain": ros_harness.domain_id}) + "\n"
    os.write(int(os.environ["READY_FD"]), ready.encode())  # one short write: atomic on a pipe
    topics, nodes = set(), set()
    deadline = time.monotonic() + 120.0
    while not (box / "stop").exists():
        assert time.monotonic() < deadline, "the parent never said stop"
        sim.advance(0.5)  # the rover publishes on
        topics.update(t for t, _ in ros_harness.probe.get_topic_names_and_types())
        nodes.update(ns.rstrip("/") + "/" + n for n, ns in ros_harness.probe.get_node_names_and_namespaces())
    (box / f"seen_{me}.json").write_text(json.dumps({"namespace": sim.namespace, "topics": sorted(topics),
                                                     "nodes": sorted(nodes)}))
"""


def test_two_test_runs_at_once_do_not_see_each_others_topics(tmp_path, ros_domain):
    (tmp_path / "test_child.py").write_text(CHILD_TEST)
    box = tmp_path / "box"
    box.mkdir()
    read_end, write_end = os.pipe()
    procs, outs = [], []
    try:
        for mode in ("in_process", "process"):
            env = dict(os.environ, ISOLATION_BOX=str(box), CHILD_MODE=mode, READY_FD=str(write_end))
            out = open(tmp_path / f"{mode}.out", "wb")
            outs.append(out)
            procs.append(
                subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "pytest",
                        "-q",
                        "-p",
                        "no:cacheprovider",
                        "-o",
                        "addopts=",
                        str(tmp_path / "test_child.py"),
                    ],
                    cwd=tmp_path,
                    env=env,
                    stdout=out,
                    stderr=subprocess.STDOUT,
                    pass_fds=(write_end,),
                )
            )
        os.close(write_end)
        write_end = None
        ready, buf, deadline = [], b"", time.monotonic() + 120.0
        while len(ready) < 2:  # both children say where they are (a bounded wait on the pipe)
            readable, _, _ = select.select([read_end], [], [], max(0.0, deadline - time.monotonic()))
            chunk = os.read(read_end, 4096) if readable else b""
            assert chunk, (
                f"{len(ready)} of 2 children ready within 120 s",
                [f.read_text()[-3000:] for f in sorted(tmp_path.glob("*.out"))],
            )
            buf += chunk
            *lines, buf = buf.split(b"\n")
            ready += [json.loads(line) for line in lines if line]
        domains = [r["domain"] for r in ready]
        assert len(set(domains)) == 2 and ros_domain not in domains, (domains, ros_domain)
        # control: on its own domain, each child's rover is plain to see (so had the other been
        # on that domain, it would have seen it too in the time it looked)
        for r in ready:
            with RosHarness(r["domain"]) as h:
                odom = f"{r['namespace']}/odom"
                assert h.spin_until(
                    lambda: odom in {t for t, _ in h.probe.get_topic_names_and_types()}, 30.0
                ), f"{odom} not visible on domain {r['domain']}"
    finally:
        (box / "stop").write_text("")
        os.close(read_end)
        if write_end is not None:
            os.close(write_end)
        for p in procs:
            try:
                p.wait(timeout=120)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for out in outs:
            out.close()
    outputs = [(tmp_path / f"{mode}.out").read_text()[-3000:] for mode in ("in_process", "process")]
    assert all(p.returncode == 0 for p in procs), outputs
    seen = [json.loads(f.read_text()) for f in sorted(box.glob("seen_*.json"))]
    assert len(seen) == 2
    for mine, other in (seen, seen[::-1]):
        ns, foreign = mine["namespace"], other["namespace"]
        assert f"{ns}/odom" in mine["topics"] and f"{ns}/simulator" in mine["nodes"]
        assert not [t for t in mine["topics"] if t.startswith(foreign + "/")], mine["topics"]
        assert not [n for n in mine["nodes"] if n.startswith(foreign + "/")], mine["nodes"]
        # everything it saw is its own or global
        assert all(t.startswith(ns + "/") or t.count("/") == 1 for t in mine["topics"]), mine["topics"]


def test_dds_stays_on_this_host(rover_sim, ros_harness):
    """LOCALHOST discovery for the test process and its children, and what that means on the
    wire: every participant (the test's and the simulator process's) announces only unicast
    locators at this host's own addresses (delivered over the loopback device) or shared
    memory, no multicast, and no socket sits on the domain's multicast ports."""
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_STATIC_PEERS" not in os.environ and "ROS_DISCOVERY_SERVER" not in os.environ
    sim = rover_sim("flat", start=(1.5, 2.5), mode="process")
    env = dict(
        e.split(b"=", 1)
        for e in open(f"/proc/{sim.process.pid}/environ", "rb").read().split(b"\0")
        if b"=" in e
    )
    assert env[b"ROS_AUTOMATIC_DISCOVERY_RANGE"] == b"LOCALHOST"
    assert env[b"ROS_DOMAIN_ID"] == str(ros_harness.domain_id).encode()
    # the child has the test's Fast DDS profile: the packaged quick-discovery one unless the user
    # configures Fast DDS (then theirs, left alone); the checks below cover its participants
    mine, quick = os.environ.get(QUICK_DISCOVERY_VARIABLE), str(quick_discovery_profile())
    assert env.get(QUICK_DISCOVERY_VARIABLE.encode()) == (None if mine is None else mine.encode())
    users = {k: v for k, v in os.environ.items() if (k, v) != (QUICK_DISCOVERY_VARIABLE, quick)}
    assert (mine == quick) == (use_quick_discovery(users) is not None)
    heard = spdp_locators(ros_harness.domain_id, participants=2, timeout=30.0)
    assert len(heard) >= 2  # this process's participant and the simulator's
    for prefix, locators in heard.items():
        assert locators, prefix
        for loc in locators:
            assert not loc.multicast, (prefix, loc)
            assert loc.kind in ("UDPv4", "SHM"), (prefix, loc)
            if loc.kind == "UDPv4":
                assert is_local(loc.address), (prefix, loc, sorted(host_addresses()))
    mcast = set(multicast_ports(ros_harness.domain_id))
    for pid in ("self", sim.process.pid):
        socks = process_sockets(pid)
        assert any(s.protocol == "udp" for s in socks), pid  # the check looks at DDS's sockets
        assert not [s for s in socks if s.local_port in mcast], (pid, socks)


def _spdp_datagram(locators: list[tuple[int, str, int]]) -> bytes:
    """An RTPS message with one SPDP DATA(p) (little endian) carrying ``locators``
    (parameter id, IPv4 address, port)."""
    params = b""
    for pid, addr, port in locators:
        value = struct.pack("<iI", 1, port) + b"\0" * 12 + socket.inet_aton(addr)
        params += struct.pack("<HH", pid, len(value)) + value
    params += struct.pack("<HH", 0x0001, 0)
    payload = b"\x00\x03\x00\x00" + params  # PL_CDR_LE
    body = (
        struct.pack("<HH", 0, 16)
        + b"\x00\x01\x00\xc7"
        + b"\x00\x01\x00\xc2"
        + struct.pack("<iI", 0, 1)
        + payload
    )
    sub = bytes([0x15, 0x05]) + struct.pack("<H", len(body)) + body  # DATA, E and D flags
    return b"RTPS\x02\x03\x01\x0f" + bytes(range(12)) + sub


def test_the_locator_checks_can_fail():
    """The decoder and the address test catch what a non-local set-up would announce."""
    prefix, locs = parse_spdp(
        _spdp_datagram(
            [(0x0032, "127.0.0.1", 7410), (0x0033, "239.255.0.1", 7400), (0x0031, "198.51.100.7", 7411)]
        )
    )
    assert prefix == bytes(range(12)).hex()
    assert locs == [
        Locator("metatraffic_unicast", "UDPv4", "127.0.0.1", 7410),
        Locator("metatraffic_multicast", "UDPv4", "239.255.0.1", 7400),
        Locator("default_unicast", "UDPv4", "198.51.100.7", 7411),
    ]
    assert [loc.multicast for loc in locs] == [False, True, False]
    assert is_local("127.0.0.1") and not is_local("198.51.100.7")  # TEST-NET-2: no host has it
    assert parse_spdp(b"RTPX" + bytes(40)) is None
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        assert any(
            x.local == "127.0.0.1" and x.local_port == port and x.protocol == "udp" for x in process_sockets()
        )
