"""Bags (rosbag2 v9 metadata + MCAP): round trips, other readers, metadata layout, recovery
after SIGKILL, corruption and truncation detected, the recorder and player nodes."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from rocker_bogie_sim.bags import BagReader, BagWriter, check_metadata, message_definition, qos_dict
from rocker_bogie_sim.bags.physics import PHYSICS_TOPIC, PHYSICS_TYPE, physics_step_cdr, physics_step_from_cdr
from rocker_bogie_sim.bags.typestore import package_typestore
from rocker_bogie_sim.errors import BagError
from rocker_bogie_sim.model.kinematics import body_quaternion
from rocker_bogie_sim.model.params import load_vehicle
from rocker_bogie_sim.model.simulator import Simulator
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.nodes.bag_player import BagPlayerNode
from rocker_bogie_sim.nodes.bag_recorder import BagRecorderNode
from rocker_bogie_sim.ros import qos
from rocker_bogie_sim.ros.interfaces import message_class

BIN = Path(sys.executable).parent
ACK_SLICE = Duration(nanoseconds=100_000_000)  # one slice of a bounded wait for acknowledgements


def strings(n, start=0):
    return [serialize_message(String(data=f"message {k:06d}")) for k in range(start, start + n)]


def physics_messages(n=20):
    sim = Simulator(load_vehicle("rocky3"), load_terrain("flat"))
    sim.reset(1.5, 2.5, 0.0)
    sim.set_command(speed=0.05)
    out = []
    for _ in range(n):
        sim.step()
        rec = sim.record()
        out.append(
            (
                int(round(rec["time"][0] * 1e9)),
                physics_step_cdr(
                    rec,
                    body_quaternion(sim.config),
                    sim.contact.point,
                    ["rock"] * 6,
                    float(sim.last_dt[0]),
                    "running",
                ),
            )
        )
    return out


@pytest.fixture
def sample(tmp_path):
    """A bag of two topics across three files, with the package's own type in it."""
    path = tmp_path / "sample"
    data = strings(300)
    phys = physics_messages(20)
    with BagWriter(path, split_size=6000, chunk_size=2048, compression="zstd") as w:
        w.add_topic("/chatter", "std_msgs/msg/String", [qos_dict(depth=7)])
        w.add_topic(PHYSICS_TOPIC, PHYSICS_TYPE)
        k = 0
        for i, d in enumerate(data):
            w.write("/chatter", d, 1_000_000 * i)
            if i % 15 == 0 and k < len(phys):
                w.write(PHYSICS_TOPIC, phys[k][1], 1_000_000 * i + 1)
                k += 1
    return path, data, [p[1] for p in phys]


def test_round_trip_byte_for_byte_across_split_files(sample):
    path, data, phys = sample
    r = BagReader(path)
    assert len(r.files) >= 2 and [f.name for f in r.files] == [
        f"sample_{k}.mcap" for k in range(len(r.files))
    ]
    msgs = list(r.messages())
    assert [m.data for m in msgs if m.topic == "/chatter"] == data
    assert [m.data for m in msgs if m.topic == PHYSICS_TOPIC] == phys
    assert [m.log_time_ns for m in msgs] == sorted(m.log_time_ns for m in msgs)
    assert r.topics["/chatter"]["qos"][0]["depth"] == 7


def test_metadata_is_jazzy_v9(sample):
    path, data, _ = sample
    doc = yaml.safe_load((path / "metadata.yaml").read_text())
    info = check_metadata(doc)
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    assert info["message_count"] == len(data) + 20
    t = {x["topic_metadata"]["name"]: x for x in info["topics_with_message_count"]}
    q = t["/chatter"]["topic_metadata"]["offered_qos_profiles"][0]
    assert q["reliability"] == "reliable" and q["durability"] == "volatile" and q["history"] == "keep_last"
    assert q["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert (
        t["/chatter"]["topic_metadata"]["type_description_hash"]
        == message_definition("std_msgs/msg/String")[1]
    )
    # the v8 habit of a QoS string is refused, as is a count that does not add up
    bad = yaml.safe_load((path / "metadata.yaml").read_text())
    bad["rosbag2_bagfile_information"]["topics_with_message_count"][0]["topic_metadata"][
        "offered_qos_profiles"
    ] = "- depth: 7"
    with pytest.raises(BagError, match="must be a list in version 9"):
        check_metadata(bad)
    bad = yaml.safe_load((path / "metadata.yaml").read_text())
    bad["rosbag2_bagfile_information"]["message_count"] += 1
    with pytest.raises(BagError, match="sum to"):
        check_metadata(bad)


def test_type_hash_matches_rclpy(harness):
    node = harness.node("hash_probe")
    node.create_publisher(String, "hash_topic", 1)
    info = node.get_publishers_info_by_topic(f"/{harness.namespace}/hash_topic")[0]
    from rocker_bogie_sim.nodes.bag_recorder import rihs01

    assert rihs01(info.topic_type_hash) == message_definition("std_msgs/msg/String")[1]


def test_rosbags_reads_and_decodes_every_message(sample):
    from rosbags.rosbag2 import Reader

    path, data, phys = sample
    store = package_typestore()
    with Reader(path) as r:
        n = 0
        for conn, t, raw in r.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == "/chatter":
                assert msg.data.startswith("message ")
            else:
                assert len(msg.wheels) == 6 and msg.wheels[0].name == "front_left" and msg.dt > 0
            n += 1
    assert n == len(data) + len(phys)


def test_mcap_ros2_decoder_decodes_every_message_from_the_embedded_definitions(sample):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path, data, phys = sample
    n = 0
    for f in sorted(path.glob("*.mcap")):
        with open(f, "rb") as fh:
            for schema, channel, message, decoded in make_reader(
                fh, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages():
                assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
                if channel.topic == PHYSICS_TOPIC:
                    assert decoded.wheels[3].name == "front_right"
                    assert sum(w.normal_force for w in decoded.wheels) > 0
                n += 1
    assert n == len(data) + len(phys)


def test_physics_step_round_trip():
    ((t, raw),) = physics_messages(1)
    msg = physics_step_from_cdr(raw)
    assert msg.stamp.sec * 10**9 + msg.stamp.nanosec == t
    assert msg.wheels[0].soil == "rock" and msg.status == "running"


def _flip_byte(path: Path, where: float) -> None:
    b = bytearray(path.read_bytes())
    k = int(len(b) * where)
    b[k] ^= 0xFF
    path.write_bytes(bytes(b))


@pytest.mark.slow
@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_a_corrupted_byte_is_detected(tmp_path, compression):
    path = tmp_path / "c"
    with BagWriter(path, chunk_size=4096, compression=compression) as w:
        w.add_topic("/chatter", "std_msgs/msg/String")
        for i, d in enumerate(strings(2000)):
            w.write("/chatter", d, i)
    original = [m.data for m in BagReader(path).messages()]
    clean = (path / "c_0.mcap").read_bytes()
    for where in (0.05, 0.2, 0.35, 0.5, 0.65, 0.8, 0.95):
        (path / "c_0.mcap").write_bytes(clean)
        _flip_byte(path / "c_0.mcap", where)
        with pytest.raises(BagError, match="corrupted"):
            BagReader(path).verify()
        try:  # reading without the full check: an error, or the untouched data, never wrong data
            assert [m.data for m in BagReader(path).messages()] == original
        except BagError as exc:
            assert "corrupted" in str(exc)
    out = subprocess.run(
        [str(BIN / "rocker_bogie"), "bag", "check", str(path)], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 2 and "corrupted" in out.stderr


def test_truncated_or_missing_files_give_clear_errors(sample, tmp_path):
    path, _, _ = sample
    with pytest.raises(BagError, match="no such directory"):
        BagReader(tmp_path / "nowhere")
    f = path / "sample_0.mcap"
    f.write_bytes(f.read_bytes()[:-100])
    with pytest.raises(BagError, match="truncated.*bag recover"):
        BagReader(path)
    f.unlink()
    with pytest.raises(BagError, match="sample_0.mcap listed in metadata.yaml is missing"):
        BagReader(path)
    (path / "metadata.yaml").unlink()
    with pytest.raises(BagError, match="metadata.yaml missing"):
        BagReader(path)
    (path / "metadata.yaml").write_text("rosbag2_bagfile_information: [")
    with pytest.raises(BagError, match="not valid YAML"):
        BagReader(path)


def test_writer_refuses_an_existing_bag_and_unknown_types(sample):
    path, _, _ = sample
    with pytest.raises(BagError, match="already exists"):
        BagWriter(path)
    w = BagWriter(path.parent / "fresh")
    with pytest.raises(BagError, match="unknown message type 'foo/msg/Bar'"):
        w.add_topic("/x", "foo/msg/Bar")
    with pytest.raises(BagError, match="was not added"):
        w.write("/y", b"", 0)
    w.close()


# -- recorder and player nodes ------------------------------------------------------------------


def test_recorder_round_trip_through_dds(harness, tmp_path):
    ns = harness.namespace
    src = harness.node("source")
    latched = src.create_publisher(
        String,
        "latched",
        QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        ),
    )
    latched.publish(String(data="terrain-like"))
    pub = src.create_publisher(
        String, "chatter", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    )
    rec = harness.add(
        BagRecorderNode(
            **harness.kw(output=str(tmp_path / "rec"), topics=["chatter", "latched"], discovery_period=0.05)
        )
    )
    handed = []  # the bytes the recorder's raw subscription handed to the writer
    write = rec.writer.write
    rec.writer.write = lambda topic, data, *a: (
        handed.append(bytes(data)) if topic.endswith("/chatter") else None,
        write(topic, data, *a),
    )
    assert harness.spin_until(
        lambda: pub.get_subscription_count() > 0 and rec.counts.get(f"/{ns}/latched", 0) == 1
    )
    sent = [String(data=f"m{k}") for k in range(200)]
    for m in sent:
        pub.publish(m)
    assert harness.spin_until(lambda: rec.counts.get(f"/{ns}/chatter", 0) == len(sent))
    rec.close()
    r = BagReader(tmp_path / "rec")
    got = [m.data for m in r.messages([f"/{ns}/chatter"])]
    from rclpy.serialization import deserialize_message

    assert got == handed  # written unchanged, byte for byte
    assert [deserialize_message(d, String).data for d in got] == [m.data for m in sent]
    info = r.topics[f"/{ns}/latched"]
    assert info["qos"][0]["durability"] == "transient_local" and info["count"] == 1
    assert info["type_description_hash"] == message_definition("std_msgs/msg/String")[1]


def _recorder_process(tmp_path, ns, *params):
    cmd = [
        str(BIN / "bag_recorder"),
        "--ros-args",
        "-r",
        f"__ns:=/{ns}",
        "-p",
        f"output:={tmp_path / 'proc'}",
        "-p",
        "topics:=['chatter']",
        "-p",
        "discovery_period:=0.05",
        *params,
    ]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_closes_the_bag_on_sigint_and_sigterm(harness, tmp_path, sig):
    src = harness.node("source")
    pub = src.create_publisher(
        String, "chatter", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    )
    raw = []  # what DDS delivers, serialized (with the middleware's padding)
    src.create_subscription(
        String,
        "chatter",
        raw.append,
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
        raw=True,
    )
    proc = _recorder_process(tmp_path, harness.namespace)
    try:
        assert harness.spin_until(lambda: pub.get_subscription_count() > 1, timeout=30)
        for k in range(100):
            pub.publish(String(data=f"m{k}"))
        assert harness.spin_until(lambda: len(raw) == 100)
        # reliable delivery: every subscriber (the recorder too) acknowledged every message
        assert harness.spin_until(lambda: pub.wait_for_all_acked(ACK_SLICE))
        os.killpg(proc.pid, sig)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    r = BagReader(tmp_path / "proc")
    got = [m.data for m in r.messages()]
    from rclpy.serialization import deserialize_message

    # The same messages; the bytes can differ from the in-process copy by the middleware's
    # trailing CDR padding (inter-process delivery pads to 4 bytes).
    assert [deserialize_message(d, String).data for d in got] == [
        deserialize_message(bytes(b), String).data for b in raw
    ]
    assert len(got) == 100


@pytest.mark.slow
def test_sigkill_loses_only_the_open_chunk_and_recover_restores_the_rest(harness, tmp_path):
    src = harness.node("source")
    pub = src.create_publisher(
        String, "chatter", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    )
    chunk = 4096
    proc = _recorder_process(
        tmp_path, harness.namespace, "-p", f"chunk_size:={chunk}", "-p", "compression:=none"
    )
    f = tmp_path / "proc" / "proc_0.mcap"
    try:
        assert harness.spin_until(lambda: pub.get_subscription_count() > 0, timeout=30)
        k = 0

        def written():
            nonlocal k
            for _ in range(50):
                pub.publish(String(data=f"m{k:06d}"))
                k += 1
            return f.exists() and f.stat().st_size > 8 * chunk

        assert harness.spin_until(written, timeout=60)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    with pytest.raises(BagError, match="metadata.yaml missing"):
        BagReader(tmp_path / "proc")
    out = subprocess.run(
        [str(BIN / "rocker_bogie"), "bag", "recover", str(tmp_path / "proc")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    rep = yaml.safe_load(out.stdout)
    assert rep["files"][0]["unreadable_bytes"] < chunk + 1024  # at most the chunk being written
    got = [m.data for m in BagReader(tmp_path / "proc").messages()]
    # a contiguous prefix of what was sent, and at least everything in the closed chunks
    from rclpy.serialization import deserialize_message

    assert [deserialize_message(d, String).data for d in got] == [f"m{i:06d}" for i in range(len(got))]
    per_chunk = chunk // len(got[0])
    assert len(got) >= 8 * chunk // (len(got[0]) + 40) - per_chunk
    assert (tmp_path / "proc.broken").is_dir()


def test_player_replays_with_timing_clock_and_filter(harness, sample, tmp_path):
    path, data, phys = sample
    got, clocks = [], []
    probe = harness.node("probe")
    from rosgraph_msgs.msg import Clock

    probe.create_subscription(
        String,
        f"/{harness.namespace}/chatter",
        lambda m: got.append(m),
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
    )
    probe.create_subscription(Clock, "/clock", lambda m: clocks.append(m), qos.CLOCK)
    player = harness.add(
        BagPlayerNode(
            **harness.kw(
                bag=str(path),
                rate=2.0,
                prefix=harness.namespace,
                start_offset=0.1,
                exit_when_done=False,
                start_delay=0.3,
            )
        )
    )
    # PhysicsStep is replayed where rocker_bogie_sim_msgs is built, skipped with a note where not
    assert ("/physics" in player.skipped) == (message_class(PHYSICS_TYPE) is None)
    assert harness.spin_until(lambda: player.finished, timeout=60)
    assert harness.spin_until(lambda: len(got) >= 200, timeout=5), (len(got), got[:1])
    assert [m.data for m in got] == [f"message {k:06d}" for k in range(100, 300)]  # from 0.1 s on, in order
    assert clocks and clocks[-1].clock.sec * 10**9 + clocks[-1].clock.nanosec == 299 * 1_000_000


def test_player_refuses_a_missing_bag(harness, tmp_path):
    with pytest.raises(BagError, match="no such directory"):
        BagPlayerNode(**harness.kw(bag=str(tmp_path / "none")))
    with pytest.raises(ValueError, match="'bag' is required"):
        BagPlayerNode(**harness.kw())


def test_simulator_writes_every_model_step_into_its_physics_bag(harness, tmp_path):
    from geometry_msgs.msg import Twist

    from rocker_bogie_sim.nodes.simulator import SimulatorNode

    node = harness.add(
        SimulatorNode(
            **harness.kw(
                terrain="flat",
                real_time_factor=100.0,
                start_x=1.5,
                start_y=2.5,
                physics_bag=str(tmp_path / "phys"),
            )
        )
    )
    probe = harness.node("probe")
    pub = probe.create_publisher(Twist, "cmd_vel", qos.COMMAND)
    go = Twist()
    go.linear.x = 0.05
    assert harness.spin_until(lambda: pub.publish(go) or int(node.sim.totals.steps[0]) >= 200, timeout=60)
    steps = int(node.sim.totals.steps[0])
    harness.nodes.remove(node)
    harness.executor.remove_node(node)
    node.destroy_node()  # closes the bag
    msgs = list(BagReader(tmp_path / "phys").messages())
    assert len(msgs) == steps and {m.topic for m in msgs} == {PHYSICS_TOPIC}
    last = physics_step_from_cdr(msgs[-1].data)
    assert last.pose.position.x == pytest.approx(float(node.sim.config.x[0]), abs=1e-12)
    assert sum(w.normal_force for w in last.wheels) == pytest.approx(
        node.sim.m_t * node.sim.vehicle.g, rel=0.02
    )
    times = [m.log_time_ns for m in msgs]
    assert times == sorted(times) and len(set(times)) == len(times)  # one per step, simulated time


def test_split_by_duration_and_player_loop(harness, tmp_path):
    path = tmp_path / "dur"
    with BagWriter(path, split_duration_ns=50_000_000) as w:  # a new file every 50 ms of log time
        w.add_topic("/chatter", "std_msgs/msg/String")
        for i, d in enumerate(strings(20)):
            w.write("/chatter", d, 10_000_000 * i)
    r = BagReader(path)
    assert len(r.files) == 4 and [m.data for m in r.messages()] == strings(20)
    assert r.verify() == {"/chatter": 20}
    got = []
    probe = harness.node("probe")
    probe.create_subscription(
        String,
        f"/{harness.namespace}/chatter",
        got.append,
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
    )
    harness.add(
        BagPlayerNode(
            **harness.kw(
                bag=str(path),
                rate=10.0,
                prefix=harness.namespace,
                loop=True,
                exit_when_done=False,
                start_delay=0.3,
            )
        )
    )
    assert harness.spin_until(lambda: len(got) >= 45, timeout=30)  # around more than twice
    assert [m.data for m in got[:40]] == [f"message {k:06d}" for k in range(20)] * 2
