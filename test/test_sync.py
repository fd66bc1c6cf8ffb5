"""The lockstep protocol's parts without a ROS graph (ros/barrier.py): the two messages, the
inbox that holds messages until a round announces them, and the barrier's bookkeeping
(who is due, when the next round is, who is dropped and who comes back)."""

import pytest

from rocker_bogie_sim.errors import ProtocolError
from rocker_bogie_sim.ros.barrier import MAX_DELTA_ROUNDS, Barrier, Inbox, Ready, Tick, ns_of, tracked
from rocker_bogie_sim.ros.sync import BUSY, publish_later, published


def test_tick_and_ready_read_back_as_sent():
    t = Tick(7, 12_345_678_901, frozenset({"/a"}), frozenset({"/a", "/b"}), {"/odom": ("abc", 42)})
    back = Tick.from_msg(t.to_msg("coord"))
    assert back == t
    assert (back.time_ns, back.seqs["/odom"]) == (12_345_678_901, ("abc", 42))  # exact: integer ns
    r = Ready("/planner", "i1", "ready", 7, 12_345_678_901, 99, ("/goal",), ("/goal", "/odom"), {"/cmd": 3})
    assert Ready.from_msg(r.to_msg()) == r
    inf = Ready("/x", "i", "join", -1, 0, None, None, (), {})
    assert Ready.from_msg(inf.to_msg()).until_ns is None and Ready.from_msg(inf.to_msg()).wake is None


def test_malformed_messages_are_refused_with_the_field():
    msg = Ready("/p", "i", "ready", 1).to_msg()
    msg.status[0].message = "sleeping"
    with pytest.raises(ProtocolError, match="state 'sleeping'"):
        Ready.from_msg(msg)
    msg = Ready("/p", "i", "ready", 1).to_msg()
    msg.status[0].values[1].value = "soon"  # until_ns
    with pytest.raises(ProtocolError, match="until_ns"):
        Ready.from_msg(msg)
    tick = Tick(1, 0, frozenset(), frozenset(), {"/odom": ("a", 1)}).to_msg("c")
    tick.status[0].values[-1].value = "a:many"
    with pytest.raises(ProtocolError, match="seq:/odom"):
        Tick.from_msg(tick)


def test_only_the_protocols_and_wall_clock_topics_are_untracked():
    assert tracked("/odom") and tracked("/ns/cmd_aim")
    assert not any(map(tracked, ("/clock", "/rosout", "/parameter_events", "/diagnostics", "/ns/sync/tick")))


def _inbox(joined=True):
    box = Inbox()
    box.passing = not joined
    return box


def test_the_inbox_holds_a_message_until_a_round_announces_it():
    box, got = _inbox(), []
    r = ("/odom", 0)
    assert box.take(r, 1, lambda: got.append(1))  # before any announcement: held
    assert box.missing({"/odom": ("w", 2)}, [r]) == ["/odom #2 (have #1)"]
    assert box.take(r, 2, lambda: got.append(2))
    assert box.missing({"/odom": ("w", 2)}, [r]) == []
    box.take(r, 3, lambda: got.append(3))  # published for the next round: arrives early
    assert box.release({"/odom": ("w", 2)}) == 2
    assert got == [1, 2]  # #3 waits for its round
    box.release({"/odom": ("w", 3)})
    assert got == [1, 2, 3]


def test_two_readers_of_one_topic_each_wait_and_topics_go_in_name_order():
    box, got = _inbox(), []
    a, b, c = ("/odom", 0), ("/odom", 1), ("/cmd", 2)
    box.take(b, 1, lambda: got.append("odom b"))
    box.take(c, 1, lambda: got.append("cmd"))
    assert box.missing({"/odom": ("w", 1), "/cmd": ("v", 1)}, [a, b, c]) == ["/odom #1 (have #0)"]
    box.take(a, 1, lambda: got.append("odom a"))
    box.release({"/odom": ("w", 1), "/cmd": ("v", 1)})
    assert got == ["cmd", "odom a", "odom b"]


def test_before_joining_everything_passes_and_is_counted():
    box, got = _inbox(joined=False), []
    r = ("/planner/status", 0)
    assert not box.take(r, 1, lambda: got.append(1))  # delivered at once
    box.passing = False
    assert got == [1] and box.missing({"/planner/status": ("p", 1)}, [r]) == []  # not waited for again


def test_what_was_announced_at_joining_is_not_waited_for():
    box = _inbox()
    r = ("/odom", 0)
    box.set_baseline({"/odom": ("w", 5)}, [r])  # published before this reader existed
    assert box.missing({"/odom": ("w", 5)}, [r]) == []
    assert box.missing({"/odom": ("w", 6)}, [r]) == ["/odom #6 (have #0)"]


def test_a_restarted_writer_numbers_again_from_one():
    box, got = _inbox(), []
    r = ("/cmd", 0)
    box.take(r, 7, lambda: got.append(7))
    box.release({"/cmd": ("old", 7)})
    assert box.missing({"/cmd": ("new", 1)}, [r]) == ["/cmd #1 (have #0)"]
    box.take(r, 1, lambda: got.append("new 1"))
    assert box.missing({"/cmd": ("new", 1)}, [r]) == []
    box.release({"/cmd": ("new", 1)})
    assert got == [7, "new 1"]


def test_a_topic_no_round_names_is_not_tracked():
    box, got = _inbox(), []
    box.release({"/odom": ("w", 0)})
    assert not box.take(("/teleop", 0), 1, lambda: got.append(1))
    assert got == [1]


class Wall:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _ready(
    name, state="ready", round=0, until=None, wake=(), reads=(), seqs=None, inst="i", latest=(), holds=()
):
    return Ready(
        name, inst, state, round, 0, until, wake, tuple(reads), seqs or {}, tuple(latest), tuple(holds)
    )


def test_a_stream_read_only_for_its_newest_message_is_known_to_the_barrier():
    # Ready carries the topics a participant reads for their newest message only; a topic is
    # "latest only" while every member reading it says so and none wakes on it.
    r = _ready("/planner", reads=("/odom", "/verdicts"), wake=("/verdicts",), latest=("/odom",))
    assert Ready.from_msg(r.to_msg()).latest == ("/odom",)
    b = Barrier("sim", clock=Wall())
    b.hear(r)
    assert b.latest_readers("/odom") == 1
    assert b.latest_readers("/verdicts") is None  # read for every message
    assert b.latest_readers("/joint_states") == 0  # no member reads it
    b.hear(_ready("/mission", reads=("/odom",), latest=("/odom",)))
    assert b.latest_readers("/odom") == 2
    b.hear(_ready("/recorder", reads=("/odom",)))  # a bag recorder needs every message
    assert b.latest_readers("/odom") is None
    b.hear(_ready("/recorder", "leave"))
    assert b.latest_readers("/odom") == 2
    b.hear(_ready("/mission", reads=("/odom",), wake=("/odom",), latest=("/odom",)))  # woken by each
    assert b.latest_readers("/odom") is None
    b.hear(_ready("/user", reads=(), latest=("/odom",)))  # latest of a topic it does not read: ignored
    assert b.members["/user"].latest == frozenset()
    b.hear(_ready("/mission", reads=("/odom",), latest=("/odom",)))
    assert b.latest_readers("/odom") == 2
    b.hear(_ready("/user", reads=(), wake=("/odom",)))  # woken by it without reading it
    assert b.latest_readers("/odom") is None


def test_the_clock_waits_for_every_expected_participant():
    b = Barrier("sim", expected=["/planner", "/look"], clock=Wall())
    assert not b.started
    b.hear(_ready("/planner", "join"))
    assert not b.started
    b.hear(_ready("/look", "join"))
    assert b.started and b.next_time() == 0  # fresh members: a round now
    tick = b.begin(0)
    assert tick.due == {"/planner", "/look"} and tick.members == {"/planner", "/look"}


def test_who_is_due_and_when_the_next_round_is():
    b = Barrier("sim", clock=Wall())
    planner = dict(wake=("/verdicts",), reads=("/verdicts", "/odom"))
    look = dict(wake=("/request",), reads=("/request",))
    b.hear(_ready("/planner", "join", **planner))
    b.hear(_ready("/look", "join", **look))
    assert b.begin(0).due == {"/planner", "/look"}
    b.hear(_ready("/planner", round=1, until=ns_of(0.1), seqs={"/request": 0}, **planner))
    b.hear(_ready("/look", round=1, until=None, seqs={"/verdicts": 0}, **look))
    # the topics they publish are new in the announcement: each wakes the other once
    assert b.pending() == [] and b.next_time() == 0
    assert b.begin(0).due == {"/planner", "/look"}
    b.hear(_ready("/planner", round=2, until=ns_of(0.1), seqs={"/request": 0}, **planner))
    b.hear(_ready("/look", round=2, until=None, seqs={"/verdicts": 0}, **look))
    assert b.next_time() == ns_of(0.1)  # the planner's control step
    b.own = {"/odom": 3}  # the world ran on: odom is no one's wake topic
    assert b.begin(ns_of(0.1)).due == {"/planner"}
    b.hear(_ready("/planner", round=3, until=ns_of(0.2), seqs={"/request": 1}, **planner))  # it asked
    assert b.next_time() == ns_of(0.1)  # news for the look-ahead: a round at the same time
    t = b.begin(ns_of(0.1))
    assert t.due == {"/look"} and t.seqs["/request"] == ("i", 1)
    b.hear(_ready("/look", round=4, until=ns_of(1.0), seqs={"/verdicts": 1}, **look))  # it answered
    assert b.next_time() == ns_of(0.1)  # the answer wakes the planner at once
    assert b.begin(ns_of(0.1)).due == {"/planner"}
    b.hear(_ready("/planner", round=5, until=ns_of(0.2), seqs={"/request": 1}, **planner))
    assert b.next_time() == ns_of(0.2)
    assert b.begin(ns_of(0.2)).due == {"/planner"}  # the look-ahead's until is 1.0 s


def test_a_silent_participant_is_dropped_and_comes_back():
    wall = Wall()
    b = Barrier("sim", timeout=10.0, clock=wall)
    b.hear(_ready("/look", "join"))
    b.begin(0)
    wall.t = 9.0
    assert b.pending() == ["/look"]
    b.hear(_ready("/look", "busy", round=1))  # a heartbeat keeps it in
    wall.t = 18.0
    assert b.pending() == ["/look"]
    wall.t = 19.5
    assert b.pending() == [] and b.dropped() == ["/look"] and b.drops == 1
    assert "dropped" in b.notes[-1]
    assert b.next_time() is None  # nobody limits the world now
    b.hear(_ready("/look", "ready", round=1, until=ns_of(5.0)))  # its late answer: it is back
    assert b.dropped() == [] and b.begin(ns_of(1.0)).due == {"/look"}  # due at once, as fresh
    b.hear(_ready("/look", "join", inst="restarted"))  # a new process of the same name
    assert "rejoined" in b.notes[-1] and b.members["/look"].instance == "restarted"


def test_a_held_command_is_held_while_its_writer_is_a_member_that_will_be_asked_again():
    # Ready carries the command topics a participant holds. The barrier holds a command while
    # a member that says so is in it with a finite until and that command is the last one it
    # announced on the topic: not another writer's, not once the member is idle (until inf),
    # dropped (silent) or has left.
    r = _ready("/planner", holds=("/cmd_aim",), seqs={"/cmd_aim": 4})
    assert Ready.from_msg(r.to_msg()).holds == ("/cmd_aim",)
    assert Ready.from_msg(_ready("/x").to_msg()).holds == ()  # none: an empty value
    wall = Wall()
    b = Barrier("sim", timeout=10.0, clock=wall)
    assert not b.holds("/cmd_aim", 4)
    b.hear(_ready("/planner", "join", until=0, holds=("/cmd_aim",), seqs={"/cmd_aim": 4}))
    b.hear(_ready("/teleop", "join", until=0, seqs={"/cmd_vel": 4}))
    assert b.holds("/cmd_aim", 4) and not b.holds("/cmd_vel", 4)
    assert not b.holds("/cmd_aim", 3) and not b.holds("/cmd_aim", None)  # not the holder's last
    b.begin(0)
    b.hear(_ready("/planner", "ready", round=1, until=None, holds=("/cmd_aim",), seqs={"/cmd_aim": 4}))
    assert not b.holds("/cmd_aim", 4)  # idle: nothing makes it speak again
    b.hear(_ready("/planner", "ready", round=1, until=ns_of(0.5), holds=("/cmd_aim",), seqs={"/cmd_aim": 5}))
    assert b.holds("/cmd_aim", 5)
    wall.t = 10.5  # the teleop, due, silent past sync_timeout: dropped; the planner beats
    b.hear(_ready("/planner", "busy", round=1, until=ns_of(0.5), holds=("/cmd_aim",), seqs={"/cmd_aim": 5}))
    assert b.pending() == [] and b.dropped() == ["/teleop"] and b.holds("/cmd_aim", 5)
    b.begin(ns_of(0.5))  # the planner's round: it falls silent too, and its hold goes with it
    wall.t = 21.0
    assert b.pending() == [] and "/planner" in b.dropped() and not b.holds("/cmd_aim", 5)
    b.hear(_ready("/planner", "ready", round=2, until=ns_of(1.0), holds=("/cmd_aim",), seqs={"/cmd_aim": 5}))
    assert b.holds("/cmd_aim", 5)  # back
    b.hear(_ready("/planner", "leave", round=2))
    assert not b.holds("/cmd_aim", 5)


def test_leave_and_the_livelock_guard():
    b = Barrier("sim", clock=Wall())
    b.hear(_ready("/p", "join", wake=None, reads=("/x",)))
    b.begin(0)
    b.hear(_ready("/p", "leave", round=1))
    assert b.members == {} and b.next_time() is None
    b.hear(_ready("/q", "join"))
    b.begin(0)
    for _ in range(MAX_DELTA_ROUNDS + 1):  # asks for the same time forever
        b.hear(_ready("/q", round=b.round, until=0))
        if b.next_time() > 0:
            break
        b.begin(0)
    assert b.next_time() == 1 and "livelock" in b.notes[-1]


def test_a_message_counted_now_goes_out_later_in_the_order_of_the_counts():
    class Pub:  # what publish_later needs of an rclpy Publisher (sync counts every publish)
        def __init__(self):
            self.sent = []

        def _rbs_uncounted(self, msg):
            self.sent.append(msg)

    pub = Pub()
    first, second = publish_later(pub), publish_later(pub)
    assert published(pub) == 2 and pub.sent == []  # a tick now announces both
    first("a")
    second("b")
    assert pub.sent == ["a", "b"] and published(pub) == 2  # sent uncounted: counted once


def test_busy_is_a_marker():
    assert BUSY is not None and BUSY is not False
