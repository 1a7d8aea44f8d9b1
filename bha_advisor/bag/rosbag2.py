"""rosbag2 bag folders: the ``metadata.yaml`` beside a folder's MCAP files (no ROS needed).

A rosbag2 bag is a folder holding its storage files and ``metadata.yaml``
(``rosbag2_bagfile_information``, version 9 as Jazzy writes it): the storage identifier, the
files, and for each topic its type, serialization format, offered QoS profiles (a YAML list),
type hash (RIHS01) and message count, with the message count, start time and duration of the
bag and of each file. rosbag2 and rosbags open such a folder as a bag.

The metadata is read from each MCAP file's own summary (channels, schemas, statistics), as
``ros2 bag reindex`` does, so ``metadata.yaml`` and the channels cannot disagree; it is
written atomically (:mod:`bha_advisor.io.atomic`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from bha_advisor.bag.bags import MESSAGE_ENCODING, QOS_KEY, TYPE_HASH_KEY, BagError, open_bag
from bha_advisor.bag.mcap_format import read_summary
from bha_advisor.io.atomic import write_text
from bha_advisor.msgs.qos import QosError, parse_profiles

METADATA_NAME = "metadata.yaml"
METADATA_VERSION = 9  # rosbag2_storage BagMetadata of Jazzy
STORAGE_IDENTIFIER = "mcap"
ROS_DISTRO = "jazzy"


@dataclass(frozen=True)
class _FileSummary:
    name: str
    start_ns: int
    end_ns: int
    count: int
    topics: list[dict[str, Any]]  # topic_metadata entries, with message_count


def _summary(path: Path) -> _FileSummary:
    fh, buf = open_bag(path)
    with fh, buf:
        summary = read_summary(buf)
    stats = summary.statistics
    if stats is None:
        raise BagError(f"{path}: no readable MCAP summary (no intact summary section with statistics)")
    topics = []
    for cid, ch in sorted(summary.channels.items()):
        schema = summary.schemas.get(ch.schema_id)
        if schema is None:
            raise BagError(f"{path}: channel {ch.topic} has no schema")
        try:
            profiles = parse_profiles(ch.metadata.get(QOS_KEY, ""), f"{path}: {ch.topic}: {QOS_KEY}")
        except QosError as exc:
            raise BagError(str(exc)) from None
        topics.append({
            "topic_metadata": {
                "name": ch.topic,
                "type": schema.name,
                "serialization_format": ch.message_encoding,
                "offered_qos_profiles": [p.as_dict() for p in profiles],
                "type_description_hash": ch.metadata.get(TYPE_HASH_KEY, ""),
            },
            "message_count": int(stats.channel_message_counts.get(cid, 0)),
        })
    count = int(stats.message_count)
    start = int(stats.message_start_time) if count else 0
    end = int(stats.message_end_time) if count else 0
    return _FileSummary(path.name, start, end, count, topics)


def bag_metadata(folder: str | Path, files: Sequence[str]) -> dict[str, Any]:
    """The ``metadata.yaml`` document of a bag folder holding ``files`` (names in the folder).

    Raises:
        BagError: a file is missing, not MCAP with a summary, or not CDR.
    """
    base = Path(folder)
    if not files:
        raise BagError(f"{base}: a rosbag2 bag needs at least one storage file")
    summaries = [_summary(base / name) for name in files]
    topics: dict[tuple[str, str], dict[str, Any]] = {}
    for s in summaries:
        for t in s.topics:
            meta = t["topic_metadata"]
            if meta["serialization_format"] != MESSAGE_ENCODING:
                raise BagError(f"{base / s.name}: topic {meta['name']} is {meta['serialization_format']!r}, "
                               f"not {MESSAGE_ENCODING!r}")
            key = (meta["name"], meta["type"])
            if key in topics:
                topics[key]["message_count"] += t["message_count"]
            else:
                topics[key] = {"topic_metadata": dict(meta), "message_count": t["message_count"]}
    filled = [s for s in summaries if s.count]
    start = min((s.start_ns for s in filled), default=0)
    end = max((s.end_ns for s in filled), default=0)
    return {"rosbag2_bagfile_information": {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(s.count for s in summaries),
        "topics_with_message_count": list(topics.values()),
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": list(files),
        "files": [{"path": s.name,
                   "starting_time": {"nanoseconds_since_epoch": s.start_ns},
                   "duration": {"nanoseconds": s.end_ns - s.start_ns},
                   "message_count": s.count} for s in summaries],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }}


def write_metadata(folder: str | Path, files: Sequence[str]) -> Path:
    """Write ``folder/metadata.yaml`` (atomically) for the MCAP ``files`` of the folder.

    Raises:
        BagError: as :func:`bag_metadata`.
        OutputError: the file cannot be written.
    """
    doc = bag_metadata(folder, files)
    target = Path(folder) / METADATA_NAME
    write_text(target, yaml.safe_dump(doc, sort_keys=False, default_flow_style=False))
    return target
