"""What the recorder's flush by time costs: BagWriter write throughput and file size with
chunks closed by size only (flush_period 0) and by age as well (1.0 s, the default; 0.1 s).

Input: every message of bags/default_mission (27,887 messages of the three nodes' topics and
the physics record), written as arriving at a steady wall rate R (the writer's clock is
driven by the message count, so the chunks close exactly as they would at that rate, and the
measured CPU time is the writing alone). Prints one JSON object. Run by hand (``make bench``),
never inside the tests.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from rocker_bogie_sim.bags import BagReader, BagWriter

REPO = Path(__file__).resolve().parents[1]
RATES = (100.0, 1000.0, 10000.0)  # messages per wall second
PERIODS = (0.0, 1.0, 0.1)  # flush_period, s (0: by chunk_size only)


def load(bag: Path):
    r = BagReader(bag)
    topics = {name: info for name, info in r.topics.items()}
    return topics, [(m.topic, bytes(m.data), m.log_time_ns) for m in r.messages()]


def write(out: Path, topics, msgs, rate: float, period: float, repeats: int = 3) -> dict:
    best = None
    for _ in range(repeats):
        if out.exists():
            shutil.rmtree(out)
        clock = {"t": 0.0}
        w = BagWriter(out, flush_period=period, clock=lambda: clock["t"])
        for name, info in topics.items():
            w.add_topic(name, info["type"], info["qos"] or None, info.get("type_description_hash"))
        t0 = time.process_time()
        for k, (topic, data, log_ns) in enumerate(msgs):
            clock["t"] = k / rate
            w.write(topic, data, log_ns)
        w.close()
        cpu = time.process_time() - t0
        if best is None or cpu < best["cpu_s"]:
            size = sum(f.stat().st_size for f in out.glob("*.mcap"))
            best = {
                "cpu_s": cpu,
                "messages_per_cpu_s": len(msgs) / cpu,
                "bytes": size,
                "chunks_closed_by_age": w.time_flushes,
            }
    return best


def main() -> None:
    topics, msgs = load(REPO / "bags" / "default_mission")
    raw = sum(len(d) for _, d, _ in msgs)
    out = {
        "benchmark": "bag_flush",
        "input": {"bag": "bags/default_mission", "messages": len(msgs), "payload_bytes": raw},
        "chunk_size": 256 * 1024,
        "compression": "zstd",
        "results": [],
        "machine": {
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "processor": platform.machine(),
        },
    }
    with tempfile.TemporaryDirectory() as tmp:
        for rate in RATES:
            base = None
            for period in PERIODS:
                r = write(Path(tmp) / "b", topics, msgs, rate, period)
                base = base or r
                out["results"].append(
                    {
                        "rate_msgs_per_s": rate,
                        "flush_period_s": period,
                        **r,
                        "throughput_vs_size_only": r["messages_per_cpu_s"] / base["messages_per_cpu_s"],
                        "size_vs_size_only": r["bytes"] / base["bytes"],
                    }
                )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
