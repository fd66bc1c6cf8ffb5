"""Where DDS traffic goes, seen without root: the locators participants announce, and the
sockets a process holds.

With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (rmw_fastrtps) a participant announces itself
by unicast to 127.0.0.1 on the first 32 participant ports of its domain and has no multicast
locator. ``spdp_locators`` listens on one of those ports (on 127.0.0.1) and decodes the SPDP
announcements (RTPS DATA(p), DDSI-RTPS 2.x Sec. 8.5.3 and 9.6.2.2) into the unicast and
multicast locators each participant asks its peers to send to. Every address there being a
local address of this host (``host_addresses``: the kernel's LOCAL routes, delivered over the
loopback device) and none multicast means no DDS packet leaves the machine.
``process_sockets`` lists the IP sockets a process owns (``/proc/<pid>/net`` and its fds).

No rclpy here.
"""

from __future__ import annotations

import ipaddress
import os
import re
import select
import socket
import struct
import time
from dataclasses import dataclass
from pathlib import Path

from .errors import HarnessError, WaitTimeout

__all__ = [
    "Locator",
    "spdp_locators",
    "spdp_socket",
    "SO_TIMESTAMPNS",
    "parse_spdp",
    "spdp_port",
    "multicast_ports",
    "host_addresses",
    "is_local",
    "process_sockets",
    "Socket",
    "LOCATOR_KINDS",
]

#: Linux's SO_TIMESTAMPNS (asm-generic/socket.h; Python 3.11's socket module does not name it):
#: a datagram then comes with the time the kernel received it, as SCM_TIMESTAMPNS of the same number
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
#: DDSI-RTPS locator kinds (Fast DDS adds SHM = 16).
LOCATOR_KINDS = {1: "UDPv4", 2: "UDPv6", 4: "TCPv4", 8: "TCPv6", 16: "SHM"}
_LOCATOR_PIDS = {
    0x0031: "default_unicast",
    0x0032: "metatraffic_unicast",
    0x0033: "metatraffic_multicast",
    0x0048: "default_multicast",
}
_PID_SENTINEL = 0x0001
_SPDP_WRITER = b"\x00\x01\x00\xc2"
_DATA = 0x15
# Port mapping of DDSI-RTPS 9.6.1.1: PB 7400, DG 250, PG 2, d0 0, d1 10, d2 1, d3 11.
_PB, _DG, _PG, _D0, _D1, _D2 = 7400, 250, 2, 0, 10, 1


@dataclass(frozen=True)
class Locator:
    """One announced locator: what it is for (default_unicast, metatraffic_unicast,
    metatraffic_multicast, default_multicast), its kind (UDPv4, SHM, ...), address and port."""

    role: str
    kind: str
    address: str
    port: int

    @property
    def multicast(self) -> bool:
        return "multicast" in self.role or (
            self.kind.startswith("UDP") and ipaddress.ip_address(self.address).is_multicast
        )


def spdp_port(domain_id: int, participant_id: int) -> int:
    """The metatraffic unicast port of participant ``participant_id`` in ``domain_id``."""
    return _PB + _DG * domain_id + _D1 + _PG * participant_id


def multicast_ports(domain_id: int) -> tuple[int, int]:
    """The domain's discovery and user multicast ports (7400 + 250 d, 7401 + 250 d)."""
    return _PB + _DG * domain_id + _D0, _PB + _DG * domain_id + _D2


def _locators(params: bytes, little: bool) -> list[Locator]:
    out, k = [], 0
    end = "<" if little else ">"
    while k + 4 <= len(params):
        pid, length = struct.unpack_from(end + "HH", params, k)
        k += 4
        if pid == _PID_SENTINEL:
            break
        value = params[k : k + length]
        k += length
        role = _LOCATOR_PIDS.get(pid & 0x3FFF) if not pid & 0x8000 else None
        if role and len(value) >= 24:
            kind, port = struct.unpack_from(end + "iI", value, 0)
            raw = value[8:24]
            name = LOCATOR_KINDS.get(kind, f"kind {kind}")
            if kind == 1:
                address = str(ipaddress.IPv4Address(raw[12:]))
            elif kind == 2:
                address = str(ipaddress.IPv6Address(raw))
            else:
                address = raw.hex()
            out.append(Locator(role, name, address, port))
    return out


def parse_spdp(datagram: bytes) -> tuple[str, list[Locator]] | None:
    """(GUID prefix as hex, locators) of an RTPS message carrying a participant announcement,
    else None."""
    if len(datagram) < 20 or datagram[:4] != b"RTPS":
        return None
    prefix = datagram[8:20].hex()
    k = 20
    found: list[Locator] | None = None
    while k + 4 <= len(datagram):
        sub_id, flags = datagram[k], datagram[k + 1]
        little = bool(flags & 0x01)
        (length,) = struct.unpack_from("<H" if little else ">H", datagram, k + 2)
        body = datagram[k + 4 : k + 4 + length] if length else datagram[k + 4 :]
        if sub_id == _DATA and len(body) >= 20 and body[8:12] == _SPDP_WRITER and flags & 0x04:
            (to_qos,) = struct.unpack_from("<H" if little else ">H", body, 2)
            at = 4 + to_qos
            if flags & 0x02:  # inline QoS: skip its parameter list
                while at + 4 <= len(body):
                    pid, plen = struct.unpack_from("<HH" if little else ">HH", body, at)
                    at += 4 + plen
                    if pid == _PID_SENTINEL:
                        break
            payload = body[at:]
            if len(payload) >= 4:
                encapsulation = payload[:2]
                found = (found or []) + _locators(payload[4:], encapsulation in (b"\x00\x03", b"\x00\x01"))
        if not length:
            break
        k += 4 + length
    return (prefix, found) if found is not None else None


def spdp_socket(domain_id: int, participant_id: int = 31, timestamps: bool = False) -> socket.socket:
    """A UDP socket bound on 127.0.0.1 to the highest free participant port of ``domain_id`` at
    or below ``participant_id``, where LOCALHOST discovery's announcements arrive (ports 0-31);
    with ``timestamps`` each datagram carries the kernel's receive time (``SO_TIMESTAMPNS``)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    if timestamps:
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    for pid in range(participant_id, -1, -1):
        try:
            sock.bind(("127.0.0.1", spdp_port(domain_id, pid)))
            return sock
        except OSError:
            continue
    sock.close()
    raise HarnessError(f"every participant port of domain {domain_id} is in use")


def spdp_locators(
    domain_id: int, participants: int = 1, timeout: float = 20.0, participant_id: int = 31
) -> dict[str, list[Locator]]:
    """GUID prefix -> locators announced by each participant of ``domain_id`` heard on
    127.0.0.1 within ``timeout`` wall seconds, once at least ``participants`` were heard
    (periodic announcements come every few seconds). Listens on the highest free participant
    port at or below ``participant_id`` (LOCALHOST discovery announces to ports 0-31)."""
    sock = spdp_socket(domain_id, participant_id)
    try:
        heard: dict[str, list[Locator]] = {}
        deadline = time.monotonic() + timeout
        while len(heard) < participants:
            left = deadline - time.monotonic()
            if left <= 0:
                raise WaitTimeout(
                    f"waited {timeout:g} s (wall clock) for announcements of {participants} DDS "
                    f"participant(s) on 127.0.0.1:{sock.getsockname()[1]} (domain {domain_id}): "
                    f"heard {len(heard)}"
                )
            ready, _, _ = select.select([sock], [], [], min(left, 0.5))
            if ready:
                got = parse_spdp(sock.recv(65536))
                if got:
                    heard[got[0]] = sorted(
                        set(heard.get(got[0], []) + got[1]), key=lambda loc: (loc.role, loc.address, loc.port)
                    )
        return heard
    finally:
        sock.close()


def host_addresses() -> set[str]:
    """The IPv4 addresses the kernel delivers locally (LOCAL routes in /proc/net/fib_trie,
    over the loopback device): 127.0.0.1 and this host's own interface addresses."""
    addrs, last = {"127.0.0.1"}, None
    try:
        text = Path("/proc/net/fib_trie").read_text()
    except OSError:
        return addrs
    for line in text.splitlines():
        m = re.search(r"\|-- (\d+\.\d+\.\d+\.\d+)$", line)
        if m:
            last = m.group(1)
        elif last and "/32 host LOCAL" in line:
            addrs.add(last)
    return addrs


def is_local(address: str) -> bool:
    """A loopback address (127.0.0.0/8, ::1) or one of ``host_addresses``."""
    ip = ipaddress.ip_address(address)
    return ip.is_loopback or address in host_addresses()


@dataclass(frozen=True)
class Socket:
    """One IP socket of a process: protocol (udp, udp6, tcp, tcp6), local and remote address
    and port (remote 0.0.0.0:0 for an unconnected socket)."""

    protocol: str
    local: str
    local_port: int
    remote: str
    remote_port: int


def _address(hexaddr: str) -> tuple[str, int]:
    host, port = hexaddr.split(":")
    raw = bytes.fromhex(host)
    if len(raw) == 4:
        ip = ipaddress.IPv4Address(raw[::-1])
    else:  # four little-endian 32-bit words
        ip = ipaddress.IPv6Address(b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4)))
    return str(ip), int(port, 16)


def process_sockets(pid: int | str = "self") -> list[Socket]:
    """The IP sockets process ``pid`` holds (its own or a child's: no root needed)."""
    base = Path(f"/proc/{pid}")
    inodes = set()
    for fd in os.listdir(base / "fd"):
        try:
            m = re.match(r"socket:\[(\d+)\]", os.readlink(base / "fd" / fd))
        except OSError:
            continue
        if m:
            inodes.add(m.group(1))
    out = []
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        try:
            lines = (base / "net" / proto).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            if len(f) > 9 and f[9] in inodes:
                (lip, lport), (rip, rport) = _address(f[1]), _address(f[2])
                out.append(Socket(proto, lip, lport, rip, rport))
    return out
