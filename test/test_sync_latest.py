"""A lockstep participant's ``latest`` readers on a ROS graph (ros/sync.py, ros/runner.py):
parked between the participant's rounds (its executor does not wake for them), handed the
newest announced message at a round, and waited on again once the participant leaves (a
stand-in coordinator publishes the ticks); and the simulator sending state that only latest
readers read once a round. The nodes spin on GuardedExecutor, as a node started by its console
script does."""

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from rocker_bogie_sim.nodes.simulator import SimulatorNode
from rocker_bogie_sim.ros import qos
from rocker_bogie_sim.ros.barrier import READY_TOPIC, TICK_TOPIC, Ready, Tick
from rocker_bogie_sim.ros.runner import GuardedExecutor
from rocker_bogie_sim.ros.sync import READY_QOS, TICK_QOS, Participant, published


def _guarded(harness):
    """The harness's executor replaced by the one run_node spins a node on."""
    harness.executor.shutdown()
    harness.executor = GuardedExecutor(context=harness.ctx)


def _lockstep_simulator(harness, participants=()):
    """The simulator on flat ground in lockstep, as fast as the barrier allows, on the harness's
    GuardedExecutor; the clock waits for ``participants`` before it starts."""
    _guarded(harness)
    kw = dict(terrain="flat", start_x=1.5, start_y=2.5, real_time_factor=0.0, sync=True)
    if participants:
        kw["sync_participants"] = list(participants)
    return harness.add(SimulatorNode(**harness.kw(**kw)))


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Coordinator:
    """A stand-in coordinator: publishes the ticks and, each from a writer of its own, the
    odometry (read as latest) and a log stream; collects the participants' answers."""

    def __init__(self, harness):
        node = harness.node("coordinator")
        self.pub_tick = node.create_publisher(DiagnosticArray, TICK_TOPIC, TICK_QOS)
        self.pub_odom = node.create_publisher(Odometry, "odom", qos.STATE_PUB)
        self.pub_log = node.create_publisher(String, "log", qos.STATE_PUB)
        self.readies: list[Ready] = []
        node.create_subscription(
            DiagnosticArray, READY_TOPIC, lambda m: self.readies.append(Ready.from_msg(m)), READY_QOS
        )
        ns = f"/{harness.namespace}"
        self.odom_topic, self.log_topic = f"{ns}/odom", f"{ns}/log"

    def tick(self, n: int, due: frozenset, members: frozenset, odom_ahead: int = 0) -> None:
        """Round n at n * 0.1 s, announcing what each writer has published (the odometry's
        ``odom_ahead`` more: a message not sent yet)."""
        seqs = {
            self.odom_topic: ("w", published(self.pub_odom) + odom_ahead),
            self.log_topic: ("w", published(self.pub_log)),
        }
        self.pub_tick.publish(Tick(n, n * 100_000_000, due, members, seqs).to_msg("c"))

    def answered(self, n: int) -> bool:
        return any(r.state == "ready" and r.round == n for r in self.readies)

    def publish_odom(self, sec: int) -> None:
        """An odometry message stamped ``sec``, to tell which one a reader was handed."""
        msg = Odometry()
        msg.header.stamp.sec = sec
        self.pub_odom.publish(msg)


def test_latest_readers_are_parked_between_rounds_and_get_the_newest_message(harness):
    _guarded(harness)
    coord = Coordinator(harness)
    part = harness.node("participant")
    odoms, logs, rounds = [], [], []
    odom_sub = part.create_subscription(Odometry, "odom", odoms.append, qos.STATE_LATEST)
    part.create_subscription(String, "log", logs.append, qos.STATE_READ)

    def on_tick(t_ns):
        rounds.append((t_ns, len(odoms), len(logs)))
        return None

    sync = Participant(part, on_tick, wake=(), latest=("odom",))
    me = frozenset({part.get_fully_qualified_name()})
    ex = harness.executor

    assert harness.spin_until(
        lambda: coord.pub_odom.get_subscription_count() and coord.pub_log.get_subscription_count()
    )
    coord.tick(0, due=frozenset(), members=frozenset())
    assert harness.spin_until(lambda: any(r.state == "join" for r in coord.readies))
    assert not ex.parked(odom_sub)  # nothing is parked before a round was answered
    coord.tick(1, due=me, members=me)
    assert harness.spin_until(lambda: coord.answered(1))
    assert ex.parked(odom_sub)

    # Between rounds: five messages on each topic. The stream is taken (and held for its round);
    # the latest reader is not looked at: its messages stay in its reader's history (depth 1).
    for i in range(5):
        coord.publish_odom(i + 1)
        coord.pub_log.publish(String(data=f"log {i + 1}"))
    stream = sync.instruments.inbox.streams
    log_reader = next(r for r in sync.instruments.readers if r[0] == coord.log_topic)
    odom_reader = next(r for r in sync.instruments.readers if r[0] == coord.odom_topic)
    assert harness.spin_until(lambda: log_reader in stream and stream[log_reader].seen == 5)
    assert odom_reader not in stream or stream[odom_reader].seen == 0
    assert (odoms, logs) == ([], [])  # held until announced

    coord.tick(2, due=me, members=me)
    assert harness.spin_until(lambda: coord.answered(2))
    assert [m.header.stamp.sec for m in odoms] == [5]  # the newest announced one only
    assert [m.data for m in logs] == [f"log {i + 1}" for i in range(5)]  # every one, in order
    assert rounds[-1] == (200_000_000, 1, 5)  # the round's work saw them
    assert ex.parked(odom_sub)

    # A tick that comes before the message it announces (two topics, two writers: no order
    # between them): the reader is waited on again and the round goes on when it arrives. The
    # participant's wall-clock poll is stopped, so nothing else looks at the parked reader.
    sync.timer.cancel()
    coord.tick(3, due=me, members=me, odom_ahead=1)
    assert harness.spin_until(lambda: not ex.parked(odom_sub))
    assert not coord.answered(3)
    coord.publish_odom(6)
    assert harness.spin_until(lambda: coord.answered(3))
    assert [m.header.stamp.sec for m in odoms] == [5, 6] and ex.parked(odom_sub)

    # Leaving the barrier: waited on again.
    sync.leave()
    assert not ex.parked(odom_sub)


def test_state_read_only_for_its_newest_message_goes_out_once_a_round(harness):
    # The simulator in lockstep with one participant that reads the ground truth and the joint
    # states as latest: they go out once a round, the newest just before the tick (each round
    # sees the state of its own time), not 20 times a simulated second. A subscriber outside
    # the barrier (a viewer) needs every message: from then on they go out at the full rate.
    sim = _lockstep_simulator(harness, participants=["watcher"])
    node = harness.node("watcher")
    odoms, joints, rounds = [], [], []
    node.create_subscription(Odometry, "ground_truth/odom", odoms.append, qos.STATE_LATEST)
    node.create_subscription(JointState, "joint_states", joints.append, qos.STATE_LATEST)

    def on_tick(t_ns):
        rounds.append((t_ns, _stamp_ns(odoms[-1]), _stamp_ns(joints[-1])))
        return t_ns + 1_000_000_000  # a round each simulated second

    Participant(node, on_tick, wake=(), latest=("ground_truth/odom", "joint_states"))
    assert harness.spin_until(lambda: len(rounds) >= 5, timeout=60)
    for t_ns, odom_ns, joint_ns in rounds[1:]:
        assert abs(odom_ns - t_ns) < 1000 and abs(joint_ns - t_ns) < 1000  # the round's own state
    sent = published(sim.pub_truth), published(sim.pub_joints)
    assert max(sent) <= len(rounds) + 3, sent  # once a round (and on joining), not 20 a second

    seen = []
    viewer = harness.node("viewer")
    viewer.create_subscription(Odometry, "ground_truth/odom", seen.append, qos.STATE_READ)
    assert harness.spin_until(lambda: sim.pub_truth.get_subscription_count() == 2)
    n0, r0 = published(sim.pub_truth), len(rounds)
    assert harness.spin_until(lambda: len(rounds) >= r0 + 2, timeout=60)
    assert published(sim.pub_truth) - n0 >= 20  # a simulated second at 20 Hz
    assert harness.spin_until(lambda: len(seen) >= 20)
    for t_ns, odom_ns, joint_ns in rounds[r0 + 1 :]:  # each round still sees its own state
        assert abs(odom_ns - t_ns) < 1000 and abs(joint_ns - t_ns) < 1000
    assert published(sim.pub_joints) <= len(rounds) + 3  # the joints still once a round


def test_telemetry_read_only_for_its_newest_message_goes_out_once_a_round(harness):
    # Telemetry (5 Hz of simulated time) read as latest by the only participant: the simulator
    # counts one message a round, the newest telemetry of the round's time, and builds and sends
    # it after the tick; a round at t sees the telemetry of the last 0.2 s instant at or before
    # t, as it would among all five a second. A subscriber outside the barrier (a recorder, a
    # viewer) needs every message: from then on all go out, in order, 0.2 s apart.
    sim = _lockstep_simulator(harness, participants=["watcher"])
    node = harness.node("watcher")
    tels, rounds = [], []
    node.create_subscription(DiagnosticArray, "telemetry", tels.append, qos.STATE_LATEST)

    def on_tick(t_ns):
        rounds.append((t_ns, _stamp_ns(tels[-1]) if tels else None))
        return t_ns + 700_000_000  # rounds 0.7 s apart: three or four telemetry instants each

    Participant(node, on_tick, wake=(), latest=("telemetry",))
    assert harness.spin_until(lambda: len(rounds) >= 6, timeout=60)
    for t_ns, tel_ns in rounds[2:]:
        assert tel_ns is not None and t_ns - 200_000_000 < tel_ns <= t_ns + 1000, (t_ns, tel_ns)
    assert published(sim.pub_tel) <= len(rounds) + 3  # once a round, not 5 a simulated second

    seen = []
    viewer = harness.node("viewer")
    viewer.create_subscription(DiagnosticArray, "telemetry", seen.append, qos.STATE_READ)
    assert harness.spin_until(lambda: sim.pub_tel.get_subscription_count() == 2)
    n0, r0 = published(sim.pub_tel), len(rounds)
    assert harness.spin_until(lambda: len(rounds) >= r0 + 4, timeout=60)
    assert published(sim.pub_tel) - n0 >= 10  # 2.1 simulated s at 5 Hz
    assert harness.spin_until(lambda: len(seen) >= 10)
    steps = {_stamp_ns(b) - _stamp_ns(a) for a, b in zip(seen[1:], seen[2:])}
    assert all(abs(d - 200_000_000) < 1000 for d in steps), steps  # every one, in order
    for t_ns, tel_ns in rounds[r0 + 1 :]:  # each round still sees the newest one
        assert t_ns - 200_000_000 < tel_ns <= t_ns + 1000, (t_ns, tel_ns)


def test_telemetry_counted_for_a_tick_is_replaced_only_while_latest_readers_alone_read_it(
    harness, monkeypatch
):
    # The telemetry counted for the coming tick and sent after it: while only latest readers
    # read it, a newer one takes its place (one message counted); once another reader came
    # mid-round, each is counted and sent; when latest readers are alone again, the newest
    # replaces the last one counted. What goes out after the tick is what was counted, in order.
    sim = _lockstep_simulator(harness)
    sent = []
    alone = {"now": True}
    monkeypatch.setattr(sim.coordinator, "newest_only", lambda pub: alone["now"])
    rec = sim._record()

    def telemetry_at(t):
        sim.clock = t
        sim.publish_telemetry(sim._record(), rec["quaternion"], later=True)

    n0 = published(sim.pub_tel)
    telemetry_at(1.0)
    telemetry_at(1.2)
    assert published(sim.pub_tel) == n0 + 1 and len(sim.deferred) == 1  # the newer in its place
    alone["now"] = False  # a viewer came
    telemetry_at(1.4)
    assert published(sim.pub_tel) == n0 + 2 and len(sim.deferred) == 2
    alone["now"] = True  # it went
    telemetry_at(1.6)
    assert published(sim.pub_tel) == n0 + 2 and len(sim.deferred) == 2
    sim.deferred = [(lambda msg: sent.append(msg), build) for _, build in sim.deferred]
    sim.publish_deferred()
    assert [_stamp_ns(m) for m in sent] == [
        1_200_000_000,
        1_600_000_000,
    ]
    assert sim.deferred == [] and sim.deferred_telemetry is None
    telemetry_at(1.8)  # a new tick's: counted anew
    assert published(sim.pub_tel) == n0 + 3 and len(sim.deferred) == 1
