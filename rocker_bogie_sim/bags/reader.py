"""BagReader: the messages of a rosbag2 bag directory (metadata.yaml v9 + MCAP), in log-time
order, serialized bytes unchanged. Chunk CRCs are checked: a corrupted byte raises BagError,
as does a missing or truncated file (with the command that recovers it); nothing blocks."""

from __future__ import annotations

import heapq
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader

from ..errors import BagError
from .metadata import check_metadata

__all__ = ["BagReader", "BagMessage", "MAGIC"]

MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class BagMessage:
    topic: str
    msgtype: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


class BagReader:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"bag {self.path}: no such directory")
        if not self.path.is_dir():
            raise BagError(f"bag {self.path}: a bag is a directory holding metadata.yaml and .mcap files")
        meta = self.path / "metadata.yaml"
        if not meta.is_file():
            raise BagError(
                f"bag {self.path}: metadata.yaml missing (a recording that did not close?); "
                f"run `rocker_bogie bag recover {self.path}`"
            )
        try:
            doc = yaml.safe_load(meta.read_text())
        except yaml.YAMLError as exc:
            raise BagError(f"bag {self.path}: metadata.yaml is not valid YAML: {exc}") from None
        self.info = check_metadata(doc)
        self.files = [self.path / p for p in self.info["relative_file_paths"]]
        for f in self.files:
            if not f.is_file():
                raise BagError(f"bag {self.path}: file {f.name} listed in metadata.yaml is missing")
            size = f.stat().st_size
            with open(f, "rb") as fh:
                head = fh.read(len(MAGIC))
                fh.seek(max(0, size - len(MAGIC)))
                tail = fh.read(len(MAGIC))
            if head != MAGIC:
                raise BagError(f"bag {self.path}: {f.name} is not an MCAP file")
            if tail != MAGIC or size < 2 * len(MAGIC) + 9:
                raise BagError(
                    f"bag {self.path}: {f.name} is truncated (no MCAP footer); "
                    f"run `rocker_bogie bag recover {self.path}`"
                )
        self.topics: dict[str, dict[str, Any]] = {}
        for t in self.info["topics_with_message_count"]:
            md = t["topic_metadata"]
            self.topics[md["name"]] = {
                "type": md["type"],
                "qos": md["offered_qos_profiles"],
                "type_description_hash": md["type_description_hash"],
                "count": t["message_count"],
            }

    @property
    def message_count(self) -> int:
        return int(self.info["message_count"])

    @property
    def start_ns(self) -> int:
        return int(self.info["starting_time"]["nanoseconds_since_epoch"])

    @property
    def duration_ns(self) -> int:
        return int(self.info["duration"]["nanoseconds"])

    def _file_messages(self, f: Path, topics) -> Iterator[BagMessage]:
        try:
            with open(f, "rb") as fh:
                reader = make_reader(fh, validate_crcs=True)
                for schema, channel, msg in reader.iter_messages(topics=topics, log_time_order=True):
                    yield BagMessage(
                        channel.topic,
                        schema.name if schema else "",
                        bytes(msg.data),
                        msg.log_time,
                        msg.publish_time,
                    )
        except (McapError, ValueError, EOFError, OSError, KeyError) as exc:
            raise BagError(f"bag {self.path}: {f.name} is corrupted: {type(exc).__name__}: {exc}") from None
        except Exception as exc:  # zstd/lz4 raise their own error types on a damaged chunk
            if type(exc).__module__.split(".")[0] in ("zstandard", "lz4", "mcap", "backports"):
                raise BagError(
                    f"bag {self.path}: {f.name} is corrupted: {type(exc).__name__}: {exc}"
                ) from None
            raise

    def verify(self) -> dict[str, int]:
        """Check every byte: each file's data-section CRC (DataEnd) and summary CRC (Footer),
        then read every message (chunk CRCs). Returns messages per topic; BagError names the
        file and the part that does not match."""
        for f in self.files:
            b = f.read_bytes()
            op, length, summary_start, _, summary_crc = struct.unpack("<BQQQI", b[-8 - 29 : -8])
            end = summary_start if summary_start else len(b) - 8 - 29
            if op != 0x02 or length != 20 or not 8 + 13 <= end <= len(b) - 8 - 29 or b[end - 13] != 0x0F:
                raise BagError(f"bag {self.path}: {f.name} is corrupted: footer or data-end record damaged")
            data_crc = struct.unpack("<I", b[end - 4 : end])[0]
            if data_crc and zlib.crc32(b[: end - 13]) != data_crc:
                raise BagError(f"bag {self.path}: {f.name} is corrupted: data section CRC mismatch")
            if summary_crc and summary_start and zlib.crc32(b[summary_start : len(b) - 8 - 4]) != summary_crc:
                raise BagError(f"bag {self.path}: {f.name} is corrupted: summary section CRC mismatch")
        counts: dict[str, int] = {}
        for m in self.messages():
            counts[m.topic] = counts.get(m.topic, 0) + 1
        expected = {t: i["count"] for t, i in self.topics.items() if i["count"]}
        if counts != expected:
            raise BagError(f"bag {self.path}: read {counts} but metadata.yaml says {expected}")
        return counts

    def messages(self, topics: list[str] | None = None) -> Iterator[BagMessage]:
        """Every message (of ``topics``), in log-time order across the bag's files."""
        its = [self._file_messages(f, topics) for f in self.files]
        yield from heapq.merge(*its, key=lambda m: m.log_time_ns)
