"""metadata.yaml, version 9, as ROS 2 Jazzy's rosbag2 writes it.

Layout (``rosbag2_bagfile_information``): version, storage_identifier (mcap), duration,
starting_time, message_count, topics_with_message_count (name, type, serialization_format,
offered_qos_profiles as a list of mappings with string enums, type_description_hash),
compression_format, compression_mode, relative_file_paths, files (path, starting_time,
duration, message_count), custom_data, ros_distro.
"""

from __future__ import annotations

from typing import Any, Mapping

from ..errors import BagError

__all__ = ["qos_dict", "build_metadata", "check_metadata", "QOS_DEFAULT_DURATION"]

#: rmw's "infinite" duration as rosbag2 writes it.
QOS_DEFAULT_DURATION = {"sec": 9223372036, "nsec": 854775807}

_ENUMS = {
    "history": ("keep_last", "keep_all", "system_default", "unknown"),
    "reliability": ("reliable", "best_effort", "system_default", "best_available", "unknown"),
    "durability": ("volatile", "transient_local", "system_default", "best_available", "unknown"),
    "liveliness": ("automatic", "manual_by_topic", "system_default", "best_available", "unknown"),
}


def qos_dict(
    history: str = "keep_last",
    depth: int = 10,
    reliability: str = "reliable",
    durability: str = "volatile",
    liveliness: str = "automatic",
) -> dict[str, Any]:
    """One offered QoS profile in the v9 layout (string enums; infinite durations)."""
    d = {
        "history": history,
        "depth": int(depth),
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(QOS_DEFAULT_DURATION),
        "lifespan": dict(QOS_DEFAULT_DURATION),
        "liveliness": liveliness,
        "liveliness_lease_duration": dict(QOS_DEFAULT_DURATION),
        "avoid_ros_namespace_conventions": False,
    }
    check_qos(d, "qos")
    return d


def check_qos(q: Any, where: str) -> None:
    if not isinstance(q, Mapping):
        raise BagError(f"{where}: a QoS profile must be a mapping, got {q!r}")
    for key, allowed in _ENUMS.items():
        if q.get(key) not in allowed:
            raise BagError(f"{where}.{key} = {q.get(key)!r}; allowed: {', '.join(allowed)}")
    if not isinstance(q.get("depth"), int) or q["depth"] < 0:
        raise BagError(f"{where}.depth = {q.get('depth')!r} must be a whole number >= 0")
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        v = q.get(key)
        if not (
            isinstance(v, Mapping)
            and set(v) == {"sec", "nsec"}
            and all(isinstance(x, int) for x in v.values())
        ):
            raise BagError(f"{where}.{key} = {v!r} must be {{sec, nsec}} whole numbers")
    if not isinstance(q.get("avoid_ros_namespace_conventions"), bool):
        raise BagError(f"{where}.avoid_ros_namespace_conventions must be true or false")


def build_metadata(
    topics: list[dict[str, Any]],
    files: list[dict[str, Any]],
    custom_data: dict[str, str] | None = None,
    compression_format: str = "",
    compression_mode: str = "",
) -> dict[str, Any]:
    """topics: {name, type, serialization_format, offered_qos_profiles, type_description_hash,
    message_count}; files: {path, start_ns, end_ns, message_count}."""
    counts = sum(f["message_count"] for f in files)
    starts = [f["start_ns"] for f in files if f["message_count"]]
    ends = [f["end_ns"] for f in files if f["message_count"]]
    start = min(starts) if starts else 0
    end = max(ends) if ends else 0
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": max(0, end - start)},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": counts,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t["name"],
                    "type": t["type"],
                    "serialization_format": t.get("serialization_format", "cdr"),
                    "offered_qos_profiles": list(t["offered_qos_profiles"]),
                    "type_description_hash": t["type_description_hash"],
                },
                "message_count": int(t["message_count"]),
            }
            for t in topics
        ],
        "compression_format": compression_format,
        "compression_mode": compression_mode,
        "relative_file_paths": [f["path"] for f in files],
        "files": [
            {
                "path": f["path"],
                "starting_time": {"nanoseconds_since_epoch": f["start_ns"] if f["message_count"] else 0},
                "duration": {"nanoseconds": max(0, f["end_ns"] - f["start_ns"]) if f["message_count"] else 0},
                "message_count": f["message_count"],
            }
            for f in files
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": "jazzy",
    }
    return {"rosbag2_bagfile_information": info}


def check_metadata(doc: Any) -> dict[str, Any]:
    """Check a parsed metadata.yaml against Jazzy's v9 layout; return the information block.
    BagError names the first key that is missing or wrong."""
    if not isinstance(doc, Mapping) or "rosbag2_bagfile_information" not in doc:
        raise BagError("metadata.yaml: top-level key 'rosbag2_bagfile_information' missing")
    info = doc["rosbag2_bagfile_information"]
    required = {
        "version": int,
        "storage_identifier": str,
        "duration": Mapping,
        "starting_time": Mapping,
        "message_count": int,
        "topics_with_message_count": list,
        "compression_format": str,
        "compression_mode": str,
        "relative_file_paths": list,
        "files": list,
        "ros_distro": str,
    }
    for key, typ in required.items():
        if key not in info:
            raise BagError(f"metadata.yaml: '{key}' missing")
        if not isinstance(info[key], typ):
            raise BagError(f"metadata.yaml: '{key}' = {info[key]!r} is not a {typ.__name__}")
    if "custom_data" not in info:
        raise BagError("metadata.yaml: 'custom_data' missing")
    if info["version"] != 9:
        raise BagError(f"metadata.yaml: version = {info['version']}; this layout is version 9")
    if info["storage_identifier"] != "mcap":
        raise BagError(f"metadata.yaml: storage_identifier = {info['storage_identifier']!r}; expected 'mcap'")
    if set(info["duration"]) != {"nanoseconds"} or set(info["starting_time"]) != {"nanoseconds_since_epoch"}:
        raise BagError(
            "metadata.yaml: duration/starting_time must hold nanoseconds / nanoseconds_since_epoch"
        )
    total = 0
    for k, t in enumerate(info["topics_with_message_count"]):
        where = f"metadata.yaml: topics_with_message_count[{k}]"
        md = t.get("topic_metadata") if isinstance(t, Mapping) else None
        if not isinstance(md, Mapping):
            raise BagError(f"{where}.topic_metadata missing")
        for key in ("name", "type", "serialization_format", "offered_qos_profiles", "type_description_hash"):
            if key not in md:
                raise BagError(f"{where}.topic_metadata.{key} missing")
        if not isinstance(md["offered_qos_profiles"], list):
            raise BagError(
                f"{where}: offered_qos_profiles must be a list in version 9 (it was a string before)"
            )
        for j, q in enumerate(md["offered_qos_profiles"]):
            check_qos(q, f"{where}.offered_qos_profiles[{j}]")
        if not str(md["type_description_hash"]).startswith("RIHS01_"):
            raise BagError(
                f"{where}.type_description_hash = {md['type_description_hash']!r} is not RIHS01_..."
            )
        total += int(t.get("message_count", -1))
    if total != info["message_count"]:
        raise BagError(
            f"metadata.yaml: topic message counts sum to {total}, message_count is {info['message_count']}"
        )
    paths = [f.get("path") for f in info["files"]]
    if paths != info["relative_file_paths"]:
        raise BagError("metadata.yaml: files[].path and relative_file_paths differ")
    if sum(int(f.get("message_count", 0)) for f in info["files"]) != info["message_count"]:
        raise BagError("metadata.yaml: files' message counts do not sum to message_count")
    return dict(info)
