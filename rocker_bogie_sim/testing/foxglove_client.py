"""A Foxglove WebSocket client written from the protocol's specification (``foxglove.sdk.v1``:
JSON text frames for control, binary frames for data), independent of the SDK that serves the
live view: what the live view's tests and benchmark talk to it with, and what a user's test of
a live connection can use.

Binary frames from the server: opcode 1 message data (subscription id u32, log time u64 ns,
payload), 2 time (u64 ns), 3 service call response (service id u32, call id u32, encoding
length u32, encoding, payload). From the client: 1 message data (channel id u32, payload),
2 service call request (the same layout as the response). Little-endian throughout.
"""

from __future__ import annotations

import json
import re
import struct
import time
from dataclasses import dataclass, field
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

__all__ = ["FoxgloveClient", "SUBPROTOCOL", "Received", "live_view_address", "connect_when_up"]

SUBPROTOCOL = "foxglove.sdk.v1"


@dataclass
class Received:
    """What a client has been sent so far."""

    server_info: dict | None = None
    channels: dict[str, dict] = field(default_factory=dict)  # topic -> advertised channel
    services: dict[str, dict] = field(default_factory=dict)  # name -> advertised service
    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)  # topic -> (log ns, CDR)
    times: list[int] = field(default_factory=list)
    statuses: list[dict] = field(default_factory=list)
    parameters: list[dict] = field(default_factory=list)  # parameterValues replies, in order
    responses: dict[int, bytes] = field(default_factory=dict)  # call id -> payload
    failures: dict[int, str] = field(default_factory=dict)  # call id -> message


class FoxgloveClient:
    """One connection to ``url``; ``pump(seconds)`` reads what arrives into ``self.got``."""

    def __init__(self, url: str, subprotocol: str = SUBPROTOCOL, open_timeout: float = 10.0):
        # legacy=True: a connection held by the object, not by a ``with`` block (websockets >= 17.1)
        self.ws = connect(
            url, subprotocols=[subprotocol], open_timeout=open_timeout, max_size=None, legacy=True
        )
        self.got = Received()
        self._subs: dict[int, str] = {}  # subscription id -> topic
        self._next = 1

    # -- reading -----------------------------------------------------------------------------------
    def pump(self, seconds: float = 0.2) -> None:
        """Read for ``seconds`` wall seconds (at least one look)."""
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            try:
                frame = self.ws.recv(timeout=max(left, 0.0))
            except TimeoutError:
                return
            self._take(frame)
            if time.monotonic() >= end:
                return

    def pump_until(self, predicate, timeout: float = 10.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.pump(0.05)
        return predicate()

    def _take(self, frame) -> None:
        if isinstance(frame, str):
            self._control(json.loads(frame))
            return
        op = frame[0]
        if op == 1:
            sub, log_ns = struct.unpack_from("<IQ", frame, 1)
            topic = self._subs.get(sub)
            if topic is not None:
                self.got.messages.setdefault(topic, []).append((log_ns, bytes(frame[13:])))
        elif op == 2:
            self.got.times.append(struct.unpack_from("<Q", frame, 1)[0])
        elif op == 3:
            _, call, n = struct.unpack_from("<III", frame, 1)
            self.got.responses[call] = bytes(frame[13 + n :])

    def _control(self, msg: dict) -> None:
        op = msg.get("op")
        if op == "serverInfo":
            self.got.server_info = msg
        elif op == "advertise":
            for ch in msg["channels"]:
                self.got.channels[ch["topic"]] = ch
        elif op == "unadvertise":
            ids = set(msg["channelIds"])
            self.got.channels = {t: c for t, c in self.got.channels.items() if c["id"] not in ids}
        elif op == "advertiseServices":
            for srv in msg["services"]:
                self.got.services[srv["name"]] = srv
        elif op == "status":
            self.got.statuses.append(msg)
        elif op == "parameterValues":
            self.got.parameters.append(msg)
        elif op == "serviceCallFailure":
            self.got.failures[msg["callId"]] = msg.get("message", "")

    # -- asking ------------------------------------------------------------------------------------
    def send_json(self, msg: dict) -> None:
        self.ws.send(json.dumps(msg))

    def subscribe(self, *topics: str) -> None:
        subs = []
        for topic in topics:
            sid, self._next = self._next, self._next + 1
            self._subs[sid] = topic
            subs.append({"id": sid, "channelId": self.got.channels[topic]["id"]})
        self.send_json({"op": "subscribe", "subscriptions": subs})

    def advertise(self, channel_id: int, topic: str, schema_name: str, encoding: str = "cdr") -> None:
        self.send_json(
            {
                "op": "advertise",
                "channels": [
                    {"id": channel_id, "topic": topic, "encoding": encoding, "schemaName": schema_name}
                ],
            }
        )

    def publish(self, channel_id: int, payload: bytes) -> None:
        self.ws.send(b"\x01" + struct.pack("<I", channel_id) + payload)

    def get_parameters(self, names: list[str], request_id: str) -> None:
        self.send_json({"op": "getParameters", "parameterNames": names, "id": request_id})

    def set_parameters(self, values: dict[str, Any], request_id: str) -> None:
        params = [{"name": k, "value": v} for k, v in values.items()]
        self.send_json({"op": "setParameters", "parameters": params, "id": request_id})

    def call_service(self, name: str, call_id: int, payload: bytes, encoding: str = "cdr") -> None:
        sid = self.got.services[name]["id"]
        enc = encoding.encode()
        self.ws.send(b"\x02" + struct.pack("<III", sid, call_id, len(enc)) + enc + payload)

    def reply(self, request_id: str) -> dict | None:
        return next((p for p in self.got.parameters if p.get("id") == request_id), None)

    def close(self) -> None:
        try:
            self.ws.close()
        except (ConnectionClosed, OSError):
            pass


def live_view_address(process, timeout: float = 60.0) -> str | None:
    """The ``ws://`` address a live_view ``process`` (a ``NodeProcess``) logs when it listens,
    waited for up to ``timeout`` wall s; None if it ends or says none."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        found = re.search(r"live view at (ws://[\d.]+:\d+)", process.tail(20000))
        if found:
            return found.group(1)
        if not process.alive():
            return None
        time.sleep(0.1)
    return None


def connect_when_up(url: str, timeout: float = 60.0, alive=lambda: True) -> FoxgloveClient | None:
    """A client of ``url`` once a server listens there (tried every 0.1 wall s for up to
    ``timeout`` while ``alive()``); None if none came up."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and alive():
        try:
            return FoxgloveClient(url)
        except OSError:
            time.sleep(0.1)
    return None
