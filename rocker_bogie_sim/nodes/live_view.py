"""live_view node: the running rover served live to the Foxglove app over the Foxglove SDK's
WebSocket server (``foxglove-sdk``; the protocol foxglove_bridge speaks), with no ROS desktop.

What the app gets:

* every topic of the ROS graph that has a message definition here, as a channel with its
  ``ros2msg`` schema and the CDR bytes as they are on the wire (raw subscriptions, nothing
  decoded); a topic is subscribed in ROS only while some client subscribes to it, so an unwatched
  camera costs nothing, except the latched topics (URDF, terrain, maps, /tf_static, the planner's
  status), which are always held and sent again to each client that subscribes late;
* the simulation clock (/clock) as the server's time; a message's log time is its header stamp
  (simulated time), or the clock's last value for a message without a header;
* the parameters of the ``parameter_nodes`` (``/simulator.real_time_factor`` ...): read from a
  cache (each node's values when it comes up, then /parameter_events: the server's threads never
  wait for ROS), watched, and set through each node's own parameter service, so a value is
  validated, and refused, as ``ros2 param set`` would (an integer for a double parameter is
  taken as the double; a refusal reaches the app as an error status in the node's words);
* the simulator's ``reset`` (std_srvs/Trigger) and ``pause`` (std_srvs/SetBool) services.

From the app: publishing only to the ``client_topics`` allow-list (cmd_vel and goal_pose by
default: the Publish panel and the 3D panel's goal), only with the topic's table type and in
CDR; a message that does not decode, or holds a NaN, is refused, logged and told to the clients
(throttled: a status goes to every client). Nothing a client sends stops the node; clients may
come and go at any time.

Parameters: ``host`` (default 127.0.0.1: this machine only; another address serves anyone who
can reach it, and the node warns), ``port`` (8765; 0 picks a free one), ``client_topics``,
``parameter_nodes`` (node names, relative ones in this namespace), ``discovery_period`` (wall s
between looks for new topics), ``poll_period`` (wall s between two readings of the served
topics' subscriptions, taken in batches), ``service_timeout`` (wall s a service call from the
app may take). The live view is an observer: it never takes part in lockstep, so watching does
not change a run.
"""

from __future__ import annotations

import struct
import threading
import time
from dataclasses import dataclass, field

import foxglove
from foxglove import Channel, Context, MessageSchema, Schema, Service, ServiceSchema
from foxglove.websocket import Capability, ServerListener, StatusLevel
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterEvent
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from std_srvs.srv import SetBool, Trigger

from ..errors import RockerBogieError
from ..ros import live, qos, topics as T
from ..ros.interfaces import message_class
from ..ros.params import Param, declare_all, values
from ..ros.runner import LeanNode, run_node, take_messages

__all__ = ["LiveViewNode", "main", "PARAMS"]

PARAMS = {
    "host": Param("127.0.0.1", "address to listen on (127.0.0.1: this machine only)", read_only=True),
    "port": Param(8765, "WebSocket port (0: any free one)", (0, 65535), read_only=True),
    "client_topics": Param(
        list(live.CLIENT_TOPICS),
        f"topics a client may publish to; allowed entries: {', '.join(live.USER_TOPICS)}",
        read_only=True,
    ),
    "parameter_nodes": Param(
        ["simulator", "path_planner", "traversability"],
        "nodes whose parameters the app may read and set",
        read_only=True,
    ),
    "discovery_period": Param(1.0, "wall seconds between looks for new topics", (0.05, 60.0), read_only=True),
    "poll_period": Param(
        0.05, "wall seconds between two readings of the served topics", (0.005, 1.0), read_only=True
    ),
    "service_timeout": Param(
        2.0, "wall seconds a service call from the app may take", (0.1, 60.0), read_only=True
    ),
}

#: The simulator's services the app may call: (name in the table's namespace, type).
SERVICES = (("reset", Trigger), ("pause", SetBool))

#: Wall seconds: the same refusal is told at most once in this time, and at most STATUS_BUDGET
#: refusals in all (the rest are counted in the next one told).
LOG_PERIOD = 1.0
STATUS_BUDGET = 10

#: The parameters one setParameters request may set.
MAX_SETS = 64


@dataclass
class _Served:
    """One topic served: its channel, its ROS subscription (while wanted), its latched message."""

    msgtype: str
    channel: Channel | None  # None only while it is being announced
    latched: bool
    qos_profile: object
    stamped: bool  # the message starts with a std_msgs/Header: its stamp is the log time
    subscribers: int = 0
    subscription: object = None
    last: bytes | None = None
    log_time: int = 0


@dataclass
class _Pending:
    """Subscription changes the server's threads ask of the executor's thread."""

    lock: threading.Lock = field(default_factory=threading.Lock)
    topics: set = field(default_factory=set)
    sets: list = field(default_factory=list)  # (node, rcl_interfaces Parameter) to set


class LiveViewNode(LeanNode):
    def __init__(self, **kw):
        super().__init__("live_view", **kw)
        declare_all(self, PARAMS, check=lambda v: live.check_client_topics(list(v["client_topics"])))
        self.p = values(self, PARAMS)
        self.now_ns = 0  # the simulation clock, from /clock
        self.lock = threading.RLock()  # guards served and the client channels
        self.served: dict[str, _Served] = {}
        self.unserved: set[str] = set()  # topics without a definition here: said once
        self.pending = _Pending()
        self.wake = self.create_guard_condition(self._apply_pending)
        self.held_back = 0  # refusals not told since the last one told
        self.status_sent: dict[str, float] = {}  # refusal -> wall time it was last told
        self.status_window = [0.0, 0]  # (start, statuses told in it)
        self.param_cache: dict[str, dict] = {}  # node -> {name: ParameterValue}
        self.param_loaded: set[str] = set()
        self.param_loading: set[str] = set()
        self._create_client_publishers()
        self._create_parameter_clients()
        # the served topics' subscriptions live on a node no executor waits on, and are read in
        # batches every poll_period: a wake-up of rclpy's executor per message costs more than
        # serving the message (benchmarks/live_view.py)
        self.reader = Node(
            "live_view_reader",
            namespace=self.get_namespace(),
            context=self.context,
            start_parameter_services=False,
            enable_rosout=False,
        )
        self.clock_sub = self.reader.create_subscription(
            message_class("rosgraph_msgs/msg/Clock"), T.CLOCK, lambda _: None, 10
        )
        self.create_subscription(ParameterEvent, "/parameter_events", self._on_parameter_event, 100)
        self.fox_context = Context()
        self.server = self._start_server()
        self.discover()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.p["discovery_period"], self.discover, clock=steady)
        self.create_timer(self.p["poll_period"], self.poll, clock=steady)

    # -- set-up ------------------------------------------------------------------------------------
    def _create_client_publishers(self) -> None:
        """One publisher per allow-listed topic, made here: the server's threads only publish."""
        self.allowed: dict[str, str] = {}  # absolute name -> the table's name
        self.client_pubs: dict[str, tuple[object, type]] = {}
        table = {t.name: t for t in T.TABLE}
        for name in self.p["client_topics"]:
            entry = table[name if name in table else name.lstrip("/")]
            absolute = self.resolve_topic_name(entry.name)
            cls = message_class(entry.type)
            self.allowed[absolute] = entry.name
            self.client_pubs[absolute] = (self.create_publisher(cls, entry.name, qos.COMMAND), cls)
        self.client_channels: dict[tuple[int, int], str] = {}  # (client, channel) -> absolute topic

    def _create_parameter_clients(self) -> None:
        self.param_clients: dict[str, dict[str, object]] = {}
        for name in self.p["parameter_nodes"]:
            full = name if name.startswith("/") else f"{self.get_namespace().rstrip('/')}/{name}"
            self.param_clients[full] = {
                "list": self.create_client(ListParameters, f"{full}/list_parameters"),
                "get": self.create_client(GetParameters, f"{full}/get_parameters"),
                "set": self.create_client(SetParameters, f"{full}/set_parameters"),
            }
        self.service_clients = {
            self.resolve_service_name(name): (self.create_client(kind, name), kind) for name, kind in SERVICES
        }

    def _app_services(self) -> list[Service]:
        out = []
        for absolute, (_, kind) in self.service_clients.items():
            srv, request, response = live.service_definitions(kind)
            schema = ServiceSchema(
                srv,
                request=MessageSchema(
                    encoding="cdr",
                    schema=Schema(name=f"{srv}_Request", encoding="ros2msg", data=request.encode()),
                ),
                response=MessageSchema(
                    encoding="cdr",
                    schema=Schema(name=f"{srv}_Response", encoding="ros2msg", data=response.encode()),
                ),
            )
            out.append(Service(absolute, schema=schema, handler=self._service_handler(absolute)))
        return out

    def _start_server(self):
        host, port = self.p["host"], int(self.p["port"])
        try:
            server = foxglove.start_server(
                name="rocker_bogie_sim",
                host=host,
                port=port,
                capabilities=[
                    Capability.ClientPublish,
                    Capability.Parameters,
                    Capability.Services,
                    Capability.Time,
                ],
                server_listener=_Listener(self),
                supported_encodings=["cdr"],
                services=self._app_services(),
                context=self.fox_context,
            )
        except Exception as exc:  # noqa: BLE001 - the SDK's own error type is not public
            raise RockerBogieError(f"live view cannot listen on {host}:{port}: {exc}") from None
        if host not in ("127.0.0.1", "localhost", "::1"):
            self.get_logger().warning(
                f"listening on {host}: anyone who can reach this address can watch and drive the rover"
            )
        self.url = live.live_url(host, server.port)
        self.get_logger().info(f"live view at {self.url} (Foxglove: Open connection -> Foxglove WebSocket)")
        return server

    # -- topics ------------------------------------------------------------------------------------
    def discover(self) -> None:
        """A channel for every topic of the graph with a definition here (latched ones held),
        and the parameters of the parameter nodes that have come up."""
        self.load_parameters()
        for topic, types in self.get_topic_names_and_types():
            if topic in self.served or topic in self.unserved or not types:
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue
            msgtype = types[0]
            try:
                if message_class(msgtype) is None:
                    raise RockerBogieError("no Python type support")
                schema = Schema(name=msgtype, encoding="ros2msg", data=live.schema_text(msgtype))
            except RockerBogieError as exc:
                self.unserved.add(topic)
                self.get_logger().info(f"not serving {topic} ({msgtype}): {exc}")
                continue
            offered = [p.qos_profile for p in pubs]
            latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
            stamped = schema.data.startswith(b"std_msgs/Header header\n")
            served = _Served(msgtype, None, latched, qos.subscription_for(offered), stamped)
            with self.lock:  # known before the channel is announced: a client may subscribe at once
                self.served[topic] = served
            served.channel = Channel(topic, message_encoding="cdr", schema=schema, context=self.fox_context)
            if latched:
                self._subscribe(topic, served)

    def _subscribe(self, topic: str, served: _Served) -> None:
        served.subscription = self.reader.create_subscription(
            message_class(served.msgtype), topic, lambda _: None, served.qos_profile, raw=True
        )

    def poll(self) -> None:
        """Serve what every subscription holds now: the clock first (the log time of what has
        no header stamp, and the server's time), then each topic's messages in order."""
        clock = None
        for msg, _ in take_messages(self.clock_sub):
            clock = msg
        if clock is not None:
            self.now_ns = clock.clock.sec * 1_000_000_000 + clock.clock.nanosec
            self.server.broadcast_time(self.now_ns)
        with self.lock:
            live_ones = [s for s in self.served.values() if s.subscription is not None]
        for served in live_ones:
            for data, _ in take_messages(served.subscription):
                t = _stamp_ns(data) if served.stamped else None
                t = self.now_ns if t is None else t
                if served.latched:
                    with self.lock:
                        served.last, served.log_time = data, t
                served.channel.log(data, log_time=t)  # no lock of ours held while the SDK works

    def _apply_pending(self) -> None:
        """In the executor's thread: subscribe to topics a client now watches, drop the rest;
        make the parameter sets the app asked for."""
        self._make_sets()
        with self.pending.lock:
            todo, self.pending.topics = self.pending.topics, set()
        for topic in todo:
            with self.lock:
                served = self.served.get(topic)
                if served is None or served.latched:
                    continue
                want = served.subscribers > 0
            if want and served.subscription is None:
                self._subscribe(topic, served)
            elif not want and served.subscription is not None:
                self.reader.destroy_subscription(served.subscription)
                served.subscription = None

    def on_subscribe(self, topic: str) -> None:
        """A client subscribed (server thread): the latched message again, or a ROS subscription."""
        with self.lock:
            served = self.served.get(topic)
            if served is None:
                return
            served.subscribers += 1
            again = (served.last, served.log_time) if served.latched and served.last is not None else None
        # the late client's copy (the others see it once more: harmless)
        if again is not None and served.channel is not None:
            served.channel.log(again[0], log_time=again[1])
        self._rethink(topic, served)

    def on_unsubscribe(self, topic: str) -> None:
        with self.lock:
            served = self.served.get(topic)
            if served is None:
                return
            served.subscribers = max(0, served.subscribers - 1)
        self._rethink(topic, served)

    def _rethink(self, topic: str, served: _Served) -> None:
        """Ask the executor's thread to subscribe to a watched topic or drop an unwatched one
        (latched topics stay subscribed)."""
        if not served.latched:
            with self.pending.lock:
                self.pending.topics.add(topic)
            self.wake.trigger()

    # -- client publishing -------------------------------------------------------------------------
    def refuse(self, why: str) -> None:
        """Log a refusal and tell the clients, both throttled: the same words at most once per
        LOG_PERIOD and at most STATUS_BUDGET statuses per LOG_PERIOD in all (a status goes to
        every client, and the SDK drops a client whose control queue fills), with the count of
        the refusals held back meanwhile."""
        now = time.monotonic()
        with self.lock:
            window = self.status_window
            if now - window[0] >= LOG_PERIOD:
                window[:] = [now, 0]
            last = self.status_sent.get(why)
            if (last is not None and now - last < LOG_PERIOD) or window[1] >= STATUS_BUDGET:
                self.held_back += 1
                return
            self.status_sent[why] = now
            window[1] += 1
            held, self.held_back = self.held_back, 0
            if len(self.status_sent) > 1000:
                self.status_sent = {w: t for w, t in self.status_sent.items() if now - t < LOG_PERIOD}
        more = f" ({held} more refused meanwhile)" if held else ""
        self.get_logger().warning(f"refused: {why}{more}")
        self.server.publish_status(f"refused: {why}{more}", StatusLevel.Warning)

    def on_client_advertise(self, client_id: int, channel) -> None:
        why = live.client_topic_refusal(channel.topic, channel.encoding, channel.schema_name, self.allowed)
        if why is not None:
            self.refuse(why)
            return
        with self.lock:
            self.client_channels[(client_id, channel.id)] = channel.topic

    def on_client_unadvertise(self, client_id: int, channel_id: int) -> None:
        with self.lock:
            self.client_channels.pop((client_id, channel_id), None)

    def on_message_data(self, client_id: int, channel_id: int, data: bytes) -> None:
        with self.lock:
            topic = self.client_channels.get((client_id, channel_id))
        if topic is None:
            self.refuse(
                f"client {client_id} channel {channel_id}: not an accepted channel (see the allow-list)"
            )
            return
        pub, cls = self.client_pubs[topic]
        try:
            msg = deserialize_message(bytes(data), cls)
        except Exception as exc:  # noqa: BLE001 - any malformed payload is refused
            self.refuse(f"message on '{topic}' does not decode as {cls.__name__} CDR ({type(exc).__name__})")
            return
        bad = live.nonfinite_field(msg)
        if bad is not None:
            self.refuse(f"message on '{topic}': {bad}: must be finite")
            return
        pub.publish(msg)

    # -- parameters --------------------------------------------------------------------------------
    # The server's callbacks run on its worker threads, which also send every client's data: they
    # answer from a cache at once and never wait for ROS. The executor's thread fills the cache
    # (each node's list and get at discovery, then /parameter_events) and makes the sets.

    def load_parameters(self) -> None:
        """Ask every parameter node not yet known (or restarted) for all its parameters."""
        for node, clients in self.param_clients.items():
            ready = clients["list"].service_is_ready() and clients["get"].service_is_ready()
            if not ready:
                self.param_loaded.discard(node)
            elif node not in self.param_loaded and node not in self.param_loading:
                self.param_loading.add(node)
                future = clients["list"].call_async(ListParameters.Request())
                future.add_done_callback(lambda f, node=node: self._on_listed(node, f))

    def _on_listed(self, node: str, future) -> None:
        names = list(future.result().result.names) if future.result() is not None else []
        future = self.param_clients[node]["get"].call_async(GetParameters.Request(names=names))
        future.add_done_callback(lambda f: self._on_got(node, names, f))

    def _on_got(self, node: str, names: list[str], future) -> None:
        self.param_loading.discard(node)
        if future.result() is None:
            return
        values = {n: v for n, v in zip(names, future.result().values) if v.type != 0}
        with self.lock:
            self.param_cache[node] = values
        self.param_loaded.add(node)
        self._push(node, values)

    def _push(self, node: str, values: dict) -> None:
        if values:
            self.server.publish_parameter_values(
                [
                    foxglove.Parameter(live.parameter_name(node, n), value=live.to_native(v))
                    for n, v in values.items()
                ]
            )

    def app_get_parameters(self, names: list[str]) -> list[foxglove.Parameter]:
        """The cached values of ``names`` (all when empty), at once (a server thread)."""
        wanted = set(names)
        with self.lock:
            items = [
                (live.parameter_name(node, n), v)
                for node, values in self.param_cache.items()
                for n, v in values.items()
            ]
        return [
            foxglove.Parameter(full, value=live.to_native(v))
            for full, v in items
            if not wanted or full in wanted
        ]

    def app_set_parameters(self, params: list) -> list[foxglove.Parameter]:
        """Queue each set for its node's own set_parameters (the executor's thread makes it; a
        refusal reaches the app in the node's words); answers with the values as they are now.
        At most MAX_SETS a request."""
        if len(params) > MAX_SETS:
            self.refuse(f"setParameters with {len(params)} parameters; allowed: at most {MAX_SETS} at once")
            params = params[:MAX_SETS]
        queued = []
        for prm in params:
            where = live.split_parameter_name(prm.name, list(self.param_clients))
            if where is None:
                self.refuse(
                    f"parameter '{prm.name}': not a parameter of {', '.join(self.param_clients)}"
                    " (write /node.parameter)"
                )
                continue
            node, name = where
            with self.lock:
                current = self.param_cache.get(node, {}).get(name)
            try:
                value = live.to_ros_value(prm.get_value(), current.type if current else 0)
            except ValueError as exc:
                self.refuse(f"parameter '{prm.name}': {exc}")
                continue
            queued.append((node, ParameterMsg(name=name, value=value)))
        if queued:
            with self.pending.lock:
                self.pending.sets.extend(queued)
            self.wake.trigger()
        return self.app_get_parameters([p.name for p in params])

    def _make_sets(self) -> None:
        """In the executor's thread: the queued sets, each through its node's service."""
        with self.pending.lock:
            sets, self.pending.sets = self.pending.sets, []
        for node, prm in sets:
            client = self.param_clients[node]["set"]
            if not client.service_is_ready():
                self.refuse(f"parameter '{live.parameter_name(node, prm.name)}': {node} is not running")
                continue
            future = client.call_async(SetParameters.Request(parameters=[prm]))
            future.add_done_callback(lambda f, node=node, prm=prm: self._on_set(node, prm, f))

    def _on_set(self, node: str, prm, future) -> None:
        result = future.result().results[0] if future.result() is not None else None
        if result is None or result.successful:
            return  # the node's /parameter_events brings the new value
        full = live.parameter_name(node, prm.name)
        self.get_logger().warning(f"{full}: {result.reason}", throttle_duration_sec=LOG_PERIOD)
        self.server.publish_status(result.reason, StatusLevel.Error)

    def _on_parameter_event(self, event) -> None:
        """A parameter node's change, from ROS or from the app: into the cache and to the app."""
        if event.node not in self.param_clients:
            return
        changed = {p.name: p.value for p in list(event.new_parameters) + list(event.changed_parameters)}
        with self.lock:
            values = self.param_cache.setdefault(event.node, {})
            values.update(changed)
            for p in event.deleted_parameters:
                values.pop(p.name, None)
        self._push(event.node, changed)

    # -- services ----------------------------------------------------------------------------------
    def _call(self, client, request):
        """A service call from the SDK's blocking-task thread (not one of its workers), waited
        for up to service_timeout wall s: the app's wait, not the rover's."""
        if not client.service_is_ready():
            raise RuntimeError(f"{client.srv_name} is not available (is the simulator running?)")
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        if not done.wait(self.p["service_timeout"]):
            client.remove_pending_request(future)
            raise TimeoutError(f"{client.srv_name} did not answer within {self.p['service_timeout']:g} s")
        return future.result()

    def _service_handler(self, absolute: str):
        def handle(request) -> bytes:
            client, kind = self.service_clients[absolute]
            try:
                ros_request = deserialize_message(bytes(request.payload), kind.Request)
            except Exception as exc:  # noqa: BLE001 - a malformed request is refused
                self.refuse(f"service '{absolute}': request does not decode ({type(exc).__name__})")
                raise ValueError(f"request does not decode as {kind.__name__} CDR") from None
            return serialize_message(self._call(client, ros_request))

        return handle

    def destroy_node(self):
        self.server.stop()
        self.reader.destroy_node()
        return super().destroy_node()


def _stamp_ns(data: bytes) -> int | None:
    """The header stamp (ns) of a CDR message that starts with a std_msgs/Header: after the
    4-byte encapsulation, int32 sec and uint32 nanosec in its byte order; None if too short."""
    if len(data) < 12:
        return None
    order = "<" if data[1] & 1 else ">"
    sec, nanosec = struct.unpack_from(order + "iI", data, 4)
    return sec * 1_000_000_000 + nanosec


class _Listener(ServerListener):
    """The server's callbacks (its threads), each handed to the node; none may raise."""

    def __init__(self, node: LiveViewNode):
        self.node = node

    def _guarded(self, what, fn, *args, default=None):
        try:
            return fn(*args)
        except Exception as exc:  # noqa: BLE001 - nothing a client does stops the node
            self.node.get_logger().error(
                f"{what}: {type(exc).__name__}: {exc}", throttle_duration_sec=LOG_PERIOD
            )
            return default

    def on_subscribe(self, client, channel) -> None:
        self._guarded("subscribe", self.node.on_subscribe, channel.topic)

    def on_unsubscribe(self, client, channel) -> None:
        self._guarded("unsubscribe", self.node.on_unsubscribe, channel.topic)

    def on_client_advertise(self, client, channel) -> None:
        self._guarded("advertise", self.node.on_client_advertise, client.id, channel)

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        self._guarded("unadvertise", self.node.on_client_unadvertise, client.id, client_channel_id)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        self._guarded("message", self.node.on_message_data, client.id, client_channel_id, data)

    def on_get_parameters(self, client, param_names, request_id=None):
        return self._guarded("getParameters", self.node.app_get_parameters, list(param_names), default=[])

    def on_set_parameters(self, client, parameters, request_id=None):
        return self._guarded("setParameters", self.node.app_set_parameters, list(parameters), default=[])


def main(args=None) -> int:
    return run_node(LiveViewNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
