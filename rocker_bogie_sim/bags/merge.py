"""Merge bags into one, in log-time order (e.g. a recording and the simulator's physics bag)."""

from __future__ import annotations

import heapq
from pathlib import Path
from typing import Any

from ..errors import BagError
from .reader import BagReader
from .writer import BagWriter

__all__ = ["merge_bags"]


def merge_bags(
    output: str | Path, inputs: list[str | Path], compression: str = "zstd", basename: str | None = None
) -> dict[str, Any]:
    """Write ``output`` holding every message of ``inputs``; a topic in two inputs must have
    the same type. Returns message counts per topic."""
    if not inputs:
        raise BagError("merge: give at least one input bag")
    readers = [BagReader(p) for p in inputs]
    w = BagWriter(output, compression=compression, basename=basename)
    for r in readers:
        for topic, info in r.topics.items():
            w.add_topic(topic, info["type"], info["qos"], info["type_description_hash"])
    counts: dict[str, int] = {}
    for m in heapq.merge(*(r.messages() for r in readers), key=lambda m: m.log_time_ns):
        w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
        counts[m.topic] = counts.get(m.topic, 0) + 1
    w.close()
    return {"output": str(output), "messages": counts, "message_count": sum(counts.values())}
