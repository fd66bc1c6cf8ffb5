"""Two bags, message by message: the evidence that two runs of a mission were the same.

``compare_bags(a, b)`` reads both bags' messages topic by topic and compares them in order, as
messages: each is decoded and encoded again (rosbags' CDR, stamps included), because the
serializer a node publishes with leaves CDR's alignment padding uninitialized, so equal
messages can differ in their padding bytes. With ``log_times`` the log times are compared
too. Topics that carry
wall-clock figures by design (/diagnostics, /rosout, /parameter_events) and the lockstep
protocol's own (sync/tick, sync/ready: process instance ids) are left out unless named. A
namespace can be stripped from either bag's topic names, so that runs recorded under
different namespaces compare.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

from .reader import BagReader
from .typestore import package_typestore

__all__ = ["compare_bags", "WALL_CLOCK_TOPICS"]

#: Topics whose payloads depend on the wall clock or the process, not on simulated time.
WALL_CLOCK_TOPICS = ("/diagnostics", "/rosout", "/parameter_events")
_PROTOCOL_SUFFIXES = ("/sync/tick", "/sync/ready")


def _relative(topic: str, namespace: str) -> str:
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return topic[len(ns) :] if ns and topic.startswith(ns + "/") else topic


def canonical(data: bytes, msgtype: str) -> bytes:
    """A message's CDR bytes with the padding zeroed (decoded and encoded again), or the bytes
    as they are for a type the typestore does not know."""
    store = package_typestore()
    if msgtype not in store.fielddefs:
        return bytes(data)
    return bytes(store.serialize_cdr(store.deserialize_cdr(data, msgtype), msgtype))


def _by_topic(path: str | Path, namespace: str, wanted) -> dict[str, list]:
    out: dict[str, list] = {}
    for m in BagReader(path).messages():
        name = _relative(m.topic, namespace)
        if wanted(name):
            out.setdefault(name, []).append((m.msgtype, canonical(m.data, m.msgtype), m.log_time_ns))
    return out


def compare_bags(
    a: str | Path,
    b: str | Path,
    topics: Iterable[str] | None = None,
    *,
    namespace_a: str = "",
    namespace_b: str = "",
    log_times: bool = False,
) -> dict[str, Any]:
    """Whether bags ``a`` and ``b`` hold the same messages: per topic the same count and, in
    order, the same messages (and log times with ``log_times``). ``topics``: the
    topics to compare (names after stripping the namespaces; default every topic of either bag
    but the wall-clock and protocol ones). Returns ``identical`` and, per topic, the counts
    and the index of the first message that differs (None: none), plus the topics found in
    one bag only."""
    chosen = None if topics is None else set(topics)

    def wanted(name: str) -> bool:
        if chosen is not None:
            return name in chosen
        return name not in WALL_CLOCK_TOPICS and not name.endswith(_PROTOCOL_SUFFIXES)

    ma, mb = _by_topic(a, namespace_a, wanted), _by_topic(b, namespace_b, wanted)
    report: dict[str, Any] = {
        "a": str(a),
        "b": str(b),
        "topics": {},
        "only_in_a": sorted(set(ma) - set(mb)),
        "only_in_b": sorted(set(mb) - set(ma)),
    }
    if chosen is not None:
        report["only_in_a"] += sorted(t for t in chosen if t not in ma and t not in mb)
    same = not report["only_in_a"] and not report["only_in_b"]
    for name in sorted(set(ma) & set(mb)):
        xa, xb = ma[name], mb[name]
        first = None
        for k, (p, q) in enumerate(zip(xa, xb)):
            if p[:2] != q[:2] or (log_times and p[2] != q[2]):
                first = k
                break
        if first is None and len(xa) != len(xb):
            first = min(len(xa), len(xb))
        report["topics"][name] = {"count_a": len(xa), "count_b": len(xb), "first_difference": first}
        same = same and first is None
    report["identical"] = same
    return report
