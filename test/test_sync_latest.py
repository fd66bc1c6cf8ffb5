"""A lockstep participant's ``latest`` readers on a ROS graph (ros/sync.py, ros/runner.py):
parked between the participant's rounds (its executor does not wake for them), handed the
newest announced message at a round, and waited on again once the participant leaves. A
stand-in coordinator publishes the ticks; the node under test spins on GuardedExecutor, as a
node started by its console script does."""

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from rocker_bogie_sim.ros import qos
from rocker_bogie_sim.ros.barrier import READY_TOPIC, TICK_TOPIC, Ready, Tick
from rocker_bogie_sim.ros.runner import GuardedExecutor
from rocker_bogie_sim.ros.sync import READY_QOS, TICK_QOS, Participant, published


def test_latest_readers_are_parked_between_rounds_and_get_the_newest_message(harness):
    harness.executor = GuardedExecutor(context=harness.ctx)  # what run_node spins a node on
    coord = harness.node("coordinator")
    part = harness.node("participant")
    pub_tick = coord.create_publisher(DiagnosticArray, TICK_TOPIC, TICK_QOS)
    pub_odom = coord.create_publisher(Odometry, "odom", qos.STATE_PUB)
    pub_log = coord.create_publisher(String, "log", qos.STATE_PUB)
    readies: list[Ready] = []
    coord.create_subscription(
        DiagnosticArray, READY_TOPIC, lambda m: readies.append(Ready.from_msg(m)), READY_QOS
    )
    odoms, logs, rounds = [], [], []
    odom_sub = part.create_subscription(Odometry, "odom", odoms.append, qos.STATE_LATEST)
    part.create_subscription(String, "log", logs.append, qos.STATE_READ)

    def on_tick(t_ns):
        rounds.append((t_ns, len(odoms), len(logs)))
        return None

    sync = Participant(part, on_tick, wake=(), latest=("odom",))
    name = part.get_fully_qualified_name()
    ns = f"/{harness.namespace}"
    odom_topic, log_topic = f"{ns}/odom", f"{ns}/log"
    ex = harness.executor

    def tick(n, due):
        seqs = {odom_topic: ("w", published(pub_odom)), log_topic: ("w", published(pub_log))}
        members = frozenset({name}) if n else frozenset()
        pub_tick.publish(
            Tick(n, n * 100_000_000, frozenset({name}) if due else frozenset(), members, seqs).to_msg("c")
        )

    def answered(n):
        return any(r.state == "ready" and r.round == n for r in readies)

    assert harness.spin_until(lambda: pub_odom.get_subscription_count() and pub_log.get_subscription_count())
    tick(0, due=False)
    assert harness.spin_until(lambda: any(r.state == "join" for r in readies))
    assert not ex.parked(odom_sub)  # nothing is parked before a round was answered
    tick(1, due=True)
    assert harness.spin_until(lambda: answered(1))
    assert ex.parked(odom_sub)

    # Between rounds: five messages on each topic. The stream is taken (and held for its round);
    # the latest reader is not looked at: its messages stay in its reader's history (depth 1).
    for i in range(5):
        msg = Odometry()
        msg.header.stamp.sec = i + 1
        pub_odom.publish(msg)
        pub_log.publish(String(data=f"log {i + 1}"))
    stream = sync.instruments.inbox.streams
    log_reader = next(r for r in sync.instruments.readers if r[0] == log_topic)
    odom_reader = next(r for r in sync.instruments.readers if r[0] == odom_topic)
    assert harness.spin_until(lambda: log_reader in stream and stream[log_reader].seen == 5)
    assert odom_reader not in stream or stream[odom_reader].seen == 0
    assert (odoms, logs) == ([], [])  # held until announced

    tick(2, due=True)
    assert harness.spin_until(lambda: answered(2))
    assert [m.header.stamp.sec for m in odoms] == [5]  # the newest announced one only
    assert [m.data for m in logs] == [f"log {i + 1}" for i in range(5)]  # every one, in order
    assert rounds[-1] == (200_000_000, 1, 5)  # the round's work saw them
    assert ex.parked(odom_sub)

    # Leaving the barrier: waited on again.
    sync.leave()
    assert not ex.parked(odom_sub)
