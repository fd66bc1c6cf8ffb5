"""Recover a bag whose recorder was killed (SIGKILL, power loss): every complete, CRC-valid
chunk of every file is kept; the chunk being written when it died (truncated) is lost.

``rocker_bogie bag recover BAG`` writes the recovered bag to BAG (files rewritten with a
summary and footer, metadata.yaml regenerated from the MCAP schemas and channels) and keeps
the original as BAG.broken.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

from ..errors import BagError
from .writer import BagWriter

__all__ = ["recover_bag"]


def _index(p: Path) -> int:
    m = re.search(r"_(\d+)\.mcap$", p.name)
    return int(m.group(1)) if m else 0


def recover_bag(path: str | Path) -> dict[str, Any]:
    """Recover ``path`` in place (original kept as ``<path>.broken``); returns a report:
    messages kept per topic, files read, and the bytes that could not be read per file."""
    path = Path(path)
    if not path.is_dir():
        raise BagError(f"bag {path}: no such directory")
    files = sorted(path.glob("*.mcap"), key=_index)
    if not files:
        raise BagError(f"bag {path}: holds no .mcap file to recover")
    broken = path.with_name(path.name + ".broken")
    if broken.exists():
        raise BagError(f"{broken} exists from an earlier recovery; move it away first")
    work = path.with_name("." + path.name + ".recovering")
    if work.exists():
        shutil.rmtree(work)
    writer = BagWriter(work, basename=path.name)
    report: dict[str, Any] = {"bag": str(path), "files": [], "messages": {}}
    for f in files:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        kept, good_end, error = 0, 0, None
        size = f.stat().st_size
        with open(f, "rb") as fh:
            reader = StreamReader(fh, validate_crcs=True)
            try:
                for rec in reader.records:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                        sch = schemas.get(rec.schema_id)
                        qos = yaml.safe_load(rec.metadata.get("offered_qos_profiles", "") or "[]") or None
                        writer.add_topic(
                            rec.topic, sch.name if sch else "", qos, rec.metadata.get("topic_type_hash")
                        )
                    elif isinstance(rec, Message):
                        ch = channels[rec.channel_id]
                        writer.write(ch.topic, rec.data, rec.log_time, rec.publish_time)
                        kept += 1
                        report["messages"][ch.topic] = report["messages"].get(ch.topic, 0) + 1
                    good_end = fh.tell()
            except (McapError, EOFError, ValueError, KeyError) as exc:
                error = f"{type(exc).__name__}: {exc}"
            except Exception as exc:  # damaged compressed chunk
                if type(exc).__module__.split(".")[0] not in ("zstandard", "lz4", "backports"):
                    raise
                error = f"{type(exc).__name__}: {exc}"
        report["files"].append(
            {
                "file": f.name,
                "messages": kept,
                "bytes": size,
                "unreadable_bytes": max(0, size - good_end) if error else 0,
                "stopped_at": error,
            }
        )
    writer.close()
    path.rename(broken)
    work.rename(path)
    report["kept_original"] = str(broken)
    report["message_count"] = sum(report["messages"].values())
    return report
