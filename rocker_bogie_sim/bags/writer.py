"""BagWriter: a rosbag2 bag directory (metadata.yaml v9 + MCAP files) from serialized messages.

Each file is ``<bag>_<k>.mcap``: profile ``ros2``, one schema per type (``ros2msg`` with the
full definition embedded), one channel per topic (metadata: ``offered_qos_profiles`` as the
v9 YAML list, ``topic_type_hash``), chunked with a CRC per chunk, message indexes, a
Statistics record and summary offsets. Files are written unbuffered, so after a SIGKILL every
chunk already closed is on disk and ``recover_bag`` restores it. A chunk is closed when it
holds ``chunk_size`` bytes, or when its oldest message is 0.8 ``flush_period`` wall seconds
old (checked at every write and every ``flush_if_due`` call), so a writer whose owner calls
``flush_if_due`` at least every ``flush_period / 10`` never has more than the last 0.9
``flush_period`` unwritten (the rest of the period is left for the owner's own delays).
Optional split by size (bytes) or duration (ns of log time).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType, Writer

from .. import __version__
from ..errors import BagError
from .metadata import build_metadata, check_qos, qos_dict
from .typestore import message_definition

__all__ = ["BagWriter", "LIBRARY"]

LIBRARY = f"rocker_bogie_sim {__version__} (mcap-python)"


class _WriteThrough:
    """A file every write of which reaches the OS at once (the mcap Writer would wrap a raw
    file in a BufferedWriter, and a SIGKILL would lose the buffer along with the open chunk)."""

    def __init__(self, path: Path):
        self._raw = open(path, "xb", buffering=0)

    def write(self, data) -> int:
        view = memoryview(data)
        done = 0
        while done < len(view):
            done += self._raw.write(view[done:])
        return done

    def tell(self) -> int:
        return self._raw.tell()

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._raw.close()


@dataclass
class _Topic:
    name: str
    msgtype: str
    qos: list[dict[str, Any]]
    type_hash: str
    msgdef: str
    count: int = 0


@dataclass
class _File:
    path: Path
    stream: Any
    writer: Writer
    schemas: dict[str, int] = field(default_factory=dict)
    channels: dict[str, int] = field(default_factory=dict)
    count: int = 0
    start_ns: int = 2**63 - 1
    end_ns: int = 0


class BagWriter:
    """Write a bag; ``with BagWriter(path) as bag: bag.add_topic(...); bag.write(...)``."""

    def __init__(
        self,
        path: str | Path,
        *,
        split_size: int = 0,
        split_duration_ns: int = 0,
        chunk_size: int = 256 * 1024,
        compression: str = "zstd",
        custom_data: dict[str, str] | None = None,
        basename: str | None = None,
        flush_period: float = 1.0,
        clock=time.monotonic,
    ):
        self.path = Path(path)
        self.basename = basename or self.path.name
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f"bag {self.path}: already exists; choose a new directory")
        if compression not in ("zstd", "lz4", "none"):
            raise BagError(f"compression = {compression!r}; allowed: zstd, lz4, none")
        for name, v in (
            ("split_size", split_size),
            ("split_duration_ns", split_duration_ns),
            ("chunk_size", chunk_size),
        ):
            if not isinstance(v, int) or v < 0:
                raise BagError(f"{name} = {v!r} must be a whole number >= 0")
        if not (isinstance(flush_period, (int, float)) and math.isfinite(flush_period) and flush_period >= 0):
            raise BagError(
                f"flush_period = {flush_period!r} s must be finite and >= 0 (0: close chunks by size only)"
            )
        self.path.mkdir(parents=True, exist_ok=True)
        self.flush_period = float(flush_period)
        self.clock = clock  # wall seconds, monotonic
        self.time_flushes = 0  # chunks closed by age, not size
        self._unwritten_since: float | None = None  # when the oldest message not yet on disk came
        self.split_size = split_size
        self.split_duration_ns = split_duration_ns
        self.chunk_size = max(1024, chunk_size)
        self.compression = {
            "zstd": CompressionType.ZSTD,
            "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE,
        }[compression]
        self.custom_data = dict(custom_data or {})
        self.topics: dict[str, _Topic] = {}
        self.files: list[dict[str, Any]] = []
        self.current: _File | None = None
        self.closed = False

    # -- topics --------------------------------------------------------------------------------
    def add_topic(
        self, name: str, msgtype: str, qos: list[dict[str, Any]] | None = None, type_hash: str | None = None
    ) -> None:
        """Declare a topic: its type (``pkg/msg/Name``), the publishers' offered QoS profiles
        (v9 dicts; default one reliable, volatile, depth 10) and the type hash (default: from
        the typestore)."""
        if name in self.topics:
            if self.topics[name].msgtype != msgtype:
                raise BagError(
                    f"topic {name}: type {msgtype} differs from the recorded {self.topics[name].msgtype}"
                )
            return
        msgdef, digest = message_definition(msgtype)
        profiles = list(qos) if qos else [qos_dict()]
        for k, q in enumerate(profiles):
            check_qos(q, f"topic {name} qos[{k}]")
        self.topics[name] = _Topic(name, msgtype, profiles, type_hash or digest, msgdef)

    # -- files ---------------------------------------------------------------------------------
    def _open_file(self) -> _File:
        path = self.path / f"{self.basename}_{len(self.files)}.mcap"
        stream = _WriteThrough(path)
        w = Writer(
            stream,
            chunk_size=self.chunk_size,
            compression=self.compression,
            enable_crcs=True,
            enable_data_crcs=True,
        )
        w.start(profile="ros2", library=LIBRARY)
        self.files.append({"path": path.name, "start_ns": 0, "end_ns": 0, "message_count": 0})
        return _File(path, stream, w)

    def _finish_file(self) -> None:
        f = self.current
        if f is None:
            return
        f.writer.finish()
        f.stream.close()
        self._unwritten_since = None
        self.files[-1].update(start_ns=f.start_ns if f.count else 0, end_ns=f.end_ns, message_count=f.count)
        self.current = None

    def _channel(self, f: _File, t: _Topic) -> int:
        if t.name not in f.channels:
            if t.msgtype not in f.schemas:
                f.schemas[t.msgtype] = f.writer.register_schema(t.msgtype, "ros2msg", t.msgdef.encode())
            meta = {
                "offered_qos_profiles": yaml.safe_dump(t.qos, sort_keys=False),
                "topic_type_hash": t.type_hash,
            }
            f.channels[t.name] = f.writer.register_channel(t.name, "cdr", f.schemas[t.msgtype], meta)
        return f.channels[t.name]

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message; log time in ns (rosbag2's receive time)."""
        if self.closed:
            raise BagError(f"bag {self.path}: already closed")
        if topic not in self.topics:
            raise BagError(f"bag {self.path}: topic {topic} was not added")
        if not isinstance(log_time_ns, int) or log_time_ns < 0:
            raise BagError(f"log_time_ns = {log_time_ns!r} must be a whole number >= 0")
        f = self.current
        if f is not None and (
            (self.split_size and f.stream.tell() >= self.split_size)
            or (self.split_duration_ns and f.count and log_time_ns - f.start_ns >= self.split_duration_ns)
        ):
            self._finish_file()
            f = None
        if f is None:
            f = self.current = self._open_file()
        t = self.topics[topic]
        cid = self._channel(f, t)
        at = f.stream.tell()
        f.writer.add_message(
            cid,
            log_time_ns,
            bytes(data),
            log_time_ns if publish_time_ns is None else publish_time_ns,
            sequence=t.count,
        )
        t.count += 1
        f.count += 1
        f.start_ns = min(f.start_ns, log_time_ns)
        f.end_ns = max(f.end_ns, log_time_ns)
        if f.stream.tell() != at:  # the chunk was full and went to disk, this message with it
            self._unwritten_since = None
        elif self._unwritten_since is None:
            self._unwritten_since = self.clock()
        self.flush_if_due()

    def flush_if_due(self) -> bool:
        """Close the open chunk and write it through if its oldest message is 0.8
        ``flush_period`` old; True if it did."""
        if (
            self.flush_period <= 0
            or self._unwritten_since is None
            or self.current is None
            or self.clock() - self._unwritten_since < 0.8 * self.flush_period
        ):
            return False
        self.current.writer.flush()
        self._unwritten_since = None
        self.time_flushes += 1
        return True

    # -- closing ---------------------------------------------------------------------------------
    def metadata(self) -> dict[str, Any]:
        topics = [
            {
                "name": t.name,
                "type": t.msgtype,
                "offered_qos_profiles": t.qos,
                "type_description_hash": t.type_hash,
                "message_count": t.count,
            }
            for t in self.topics.values()
        ]
        # Chunk compression is inside the MCAP storage; rosbag2's compression_format/mode
        # name its own per-message or per-file compression, which these bags do not use.
        return build_metadata(topics, self.files, self.custom_data, "", "")

    def close(self) -> Path:
        """Finish the open MCAP file (summary, statistics, footer) and write metadata.yaml."""
        if self.closed:
            return self.path
        if self.current is None and not self.files:
            self.current = self._open_file()  # an empty bag still has one valid file
        self._finish_file()
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(yaml.safe_dump(self.metadata(), sort_keys=False))
        tmp.replace(self.path / "metadata.yaml")
        self.closed = True
        return self.path

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def duration_ns(seconds: float) -> int:
    if not (math.isfinite(seconds) and seconds >= 0):
        raise BagError(f"duration = {seconds!r} s must be finite and >= 0")
    return int(round(seconds * 1e9))
