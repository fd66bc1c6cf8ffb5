"""The recorder's flush by time (issue 18): a SIGKILL loses at most the last flush_period
(1 s wall by default) of what it received, however little data that is."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import String

from rocker_bogie_sim.bags import BagReader, BagWriter
from rocker_bogie_sim.bags.recover import recover_bag
from rocker_bogie_sim.errors import BagError

BIN = Path(sys.executable).parent


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_writer_closes_a_chunk_by_age_as_well_as_by_size(tmp_path):
    clock = FakeClock()
    w = BagWriter(tmp_path / "b", chunk_size=1 << 20, flush_period=1.0, clock=clock, compression="none")
    w.add_topic("/chatter", "std_msgs/msg/String")
    f = tmp_path / "b" / "b_0.mcap"
    for k in range(10):  # 0.0 .. 0.45 s: younger than 0.8 flush_period, all in the open chunk
        clock.t = 0.05 * k
        w.write("/chatter", serialize_message(String(data=f"m{k}")), k)
    size = f.stat().st_size
    assert w.time_flushes == 0
    clock.t = 0.79
    assert not w.flush_if_due()
    clock.t = 0.80  # the oldest message is 0.8 s old: written through, nothing is written twice
    assert w.flush_if_due() and f.stat().st_size > size and not w.flush_if_due()
    assert w.time_flushes == 1
    clock.t = 5.0  # no message since: nothing to flush
    assert not w.flush_if_due()
    w.write("/chatter", serialize_message(String(data="late")), 99)
    clock.t = 5.85
    assert w.flush_if_due()
    w.close()
    assert [deserialize_message(m.data, String).data for m in BagReader(tmp_path / "b").messages()] == [
        f"m{k}" for k in range(10)
    ] + ["late"]
    with pytest.raises(BagError, match="flush_period"):
        BagWriter(tmp_path / "c", flush_period=float("nan"))


@pytest.mark.slow
def test_sigkill_loses_at_most_the_last_second_and_recover_keeps_the_rest(harness, tmp_path):
    src = harness.node("source")
    pub = src.create_publisher(
        String, "chatter", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    )
    out = tmp_path / "killed"
    # the defaults: 256 KiB chunks (never full in this test) and flush_period 1.0 s
    proc = subprocess.Popen(
        [
            str(BIN / "bag_recorder"),
            "--ros-args",
            "-r",
            f"__ns:=/{harness.namespace}",
            "-p",
            f"output:={out}",
            "-p",
            "topics:=['chatter']",
            "-p",
            "discovery_period:=0.05",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    sent = 0
    try:
        assert harness.spin_until(lambda: pub.get_subscription_count() > 0, timeout=30)
        t_end = time.monotonic() + 3.5
        next_at = time.monotonic()

        def publish_for_a_while():  # 50 messages a second for 3.5 s (wall), ~30 bytes each
            nonlocal sent, next_at
            if time.monotonic() >= next_at:
                pub.publish(String(data=f"m{sent:06d}"))
                sent += 1
                next_at += 0.02
            return time.monotonic() >= t_end

        assert harness.spin_until(publish_for_a_while, timeout=30)
        killed_ns = time.time_ns()
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    rep = recover_bag(out)
    msgs = list(BagReader(out).messages())
    got = [deserialize_message(m.data, String).data for m in msgs]
    assert got == [f"m{k:06d}" for k in range(len(got))]  # a contiguous prefix of what was sent
    assert 0 < len(got) < sent
    # Log times are the recorder's receive times (system clock, as time.time_ns here). All it
    # received up to the last message kept is kept, and that one came less than a second
    # before the kill: at most the last second is lost.
    assert killed_ns - msgs[-1].log_time_ns < 1_000_000_000, yaml.safe_dump(rep)
