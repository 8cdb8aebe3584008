"""``adnode bag reindex``: rebuild a readable bag from its ``.mcap`` files (like ``ros2 bag
reindex``), recovering the split a killed recorder left unfinished.

The recorder closes a split at least every second and lists only closed splits in
``metadata.yaml`` (data/bag_io.py), so a ``kill -9`` leaves one ``.mcap`` without its summary and
footer, which rosbags cannot open. Reindexing reads every ``.mcap`` of the folder record by
record (mcap's StreamReader, chunk CRCs checked) up to the first damaged record:

* a complete file is kept as it is;
* a file that ends early is rewritten as a complete MCAP holding every message read before the
  damage, skipping a chunk whose CRC or compression is bad when the records around it are
  intact; the original is kept next to it as ``<file>.damaged``;
* a file with nothing readable (not an MCAP, or an open split whose first chunk never reached
  the disk) is left alone and not listed.

Then ``metadata.yaml`` is rewritten atomically from what the files hold (topics, types, QoS and
type hashes from the MCAP channels; the robot from the old metadata or a split's embedded
rosbag2 metadata). Messages still in the recorder's memory when it died (the unfinished MCAP
chunk) cannot be recovered.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from adnode_ros.data.bag_io import (
    CHUNK_SIZE,
    MCAP_LIBRARY,
    MCAP_METADATA_NAME,
    MCAP_PROFILE,
    METADATA_FILE,
    METADATA_KEY,
    BagError,
    _atomic_write_text,
    file_entry,
    rosbag2_metadata,
    topic_entry,
)

#: Suffix of a damaged original kept beside its rewritten file.
DAMAGED_SUFFIX = ".damaged"
#: Largest record the scan accepts (a corrupt length field must not allocate gigabytes), bytes.
RECORD_SIZE_LIMIT = 1 << 30
#: What a damaged file may raise while it is read: mcap's own errors (McapError), but also
#: struct.error from truncated fields, zstd / lz4 errors, UnicodeDecodeError, MemoryError-free
#: ValueErrors …; all of them end the readable part of the file.
_DAMAGE = (McapError, Exception)


@dataclass
class _Scan:
    """What one ``.mcap`` holds, read up to its first damaged record."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int = 2**63 - 1
    end_ns: int = 0
    complete: bool = False
    bad_chunks: int = 0
    problem: str = ""
    embedded_metadata: dict[str, Any] | None = None

    @property
    def count(self) -> int:
        return sum(self.counts.values())


@dataclass(frozen=True)
class FileOutcome:
    """What reindexing did with one ``.mcap``: kept, recovered or skipped, and why."""

    name: str
    action: str
    messages: int
    problem: str = ""


@dataclass(frozen=True)
class ReindexReport:
    """The files of the rebuilt bag, the messages it lists and what happened to each file."""

    path: Path
    files: list[FileOutcome]
    message_count: int
    topics: dict[str, int]


def _split_index(path: Path) -> tuple[int, str]:
    match = re.search(r"_(\d+)$", path.stem)
    return (int(match.group(1)) if match else 2**31, path.name)


def _records(path: Path, scan: _Scan) -> Iterator[Schema | Channel | Message]:
    """Schemas, channels and messages of ``path`` in file order, until the footer or the first
    damaged record (then ``scan.problem`` says what was wrong)."""
    with path.open("rb") as stream:
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=True,
                              record_size_limit=RECORD_SIZE_LIMIT)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    try:   # a chunk is used whole or not at all
                        inner = breakup_chunk(record, validate_crc=True)
                    except _DAMAGE as err:   # its framing held: skip it, read on
                        scan.bad_chunks += 1
                        scan.problem = (f"{scan.bad_chunks} damaged chunk(s) skipped "
                                        f"({type(err).__name__}: {err})")
                        continue
                    yield from (r for r in inner if isinstance(r, (Schema, Channel, Message)))
                elif isinstance(record, (Schema, Channel, Message)):
                    yield record
                elif isinstance(record, Metadata) and record.name == MCAP_METADATA_NAME:
                    try:
                        scan.embedded_metadata = yaml.safe_load(
                            record.metadata.get("serialized_metadata", ""))
                    except yaml.YAMLError:
                        pass
                elif isinstance(record, Footer):
                    scan.complete = True
        except _DAMAGE as err:
            end = (f"ends early or is damaged after {scan.count} messages "
                   f"({type(err).__name__}: {err})")
            scan.problem = f"{scan.problem}; {end}" if scan.problem else end


def _scan(path: Path) -> _Scan:
    scan = _Scan()
    for record in _records(path, scan):
        if isinstance(record, Schema):
            scan.schemas[record.id] = record
        elif isinstance(record, Channel):
            scan.channels[record.id] = record
        elif record.channel_id in scan.channels:
            scan.counts[record.channel_id] = scan.counts.get(record.channel_id, 0) + 1
            scan.start_ns = min(scan.start_ns, record.log_time)
            scan.end_ns = max(scan.end_ns, record.log_time)
    if not scan.complete and not scan.problem:
        scan.problem = "has no footer (the writer did not finish it)"
    return scan


def _rewrite(path: Path, out: Path) -> _Scan:
    """Write the readable records of ``path`` into a complete MCAP ``out``; its scan."""
    scan = _Scan()
    with out.open("xb") as stream:
        writer = McapWriter(stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        writer.start(profile=MCAP_PROFILE, library=MCAP_LIBRARY)
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for record in _records(path, scan):
            if isinstance(record, Schema) and record.id not in schema_ids:
                scan.schemas[record.id] = record
                schema_ids[record.id] = writer.register_schema(
                    name=record.name, encoding=record.encoding, data=record.data)
            elif isinstance(record, Channel) and record.id not in channel_ids:
                scan.channels[record.id] = record
                channel_ids[record.id] = writer.register_channel(
                    topic=record.topic, message_encoding=record.message_encoding,
                    schema_id=schema_ids.get(record.schema_id, 0), metadata=record.metadata)
            elif isinstance(record, Message) and record.channel_id in channel_ids:
                writer.add_message(channel_id=channel_ids[record.channel_id],
                                   log_time=record.log_time, data=record.data,
                                   publish_time=record.publish_time, sequence=record.sequence)
                scan.counts[record.channel_id] = scan.counts.get(record.channel_id, 0) + 1
                scan.start_ns = min(scan.start_ns, record.log_time)
                scan.end_ns = max(scan.end_ns, record.log_time)
        writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
    return scan


def _old_custom_data(bag: Path) -> dict[str, Any] | None:
    """``custom_data`` of the existing metadata.yaml, if it can be read."""
    try:
        info = yaml.safe_load((bag / METADATA_FILE).read_text(encoding="utf-8"))[METADATA_KEY]
        return info.get("custom_data") or None
    except (OSError, UnicodeDecodeError, yaml.YAMLError, TypeError, KeyError, AttributeError):
        return None


def _qos_profiles(channel: Channel) -> list[dict[str, Any]]:
    try:
        profiles = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "")) or []
    except yaml.YAMLError:
        return []
    return profiles if isinstance(profiles, list) else []


def reindex_bag(path: str | Path) -> ReindexReport:
    """Rebuild ``path``/metadata.yaml from its ``.mcap`` files, rewriting unfinished or
    damaged ones (module docstring). BagError when the folder holds nothing recoverable."""
    bag = Path(path)
    if not bag.is_dir():
        what = "is a file, not a bag folder" if bag.exists() else "does not exist"
        raise BagError(f"{bag}: {what}")
    mcaps = sorted(bag.glob("*.mcap"), key=_split_index)
    if not mcaps:
        raise BagError(f"{bag}: no .mcap files to reindex")
    outcomes: list[FileOutcome] = []
    files: list[dict[str, Any]] = []
    topics: dict[str, dict[str, Any]] = {}
    custom = _old_custom_data(bag)
    for mcap_path in mcaps:
        scan = _scan(mcap_path)
        action = "kept"
        if not scan.complete or scan.problem:
            if not scan.count:
                outcomes.append(FileOutcome(mcap_path.name, "skipped", 0, scan.problem))
                continue
            damaged = mcap_path.with_name(mcap_path.name + DAMAGED_SUFFIX)
            if damaged.exists():
                raise BagError(f"{damaged}: exists already; move it away before reindexing")
            tmp = mcap_path.with_name(mcap_path.name + ".reindex.tmp")
            tmp.unlink(missing_ok=True)
            first, scan = scan, _rewrite(mcap_path, tmp)
            scan.problem, scan.embedded_metadata = first.problem, first.embedded_metadata
            os.replace(mcap_path, damaged)
            os.replace(tmp, mcap_path)
            action = "recovered"
        if custom is None and isinstance(scan.embedded_metadata, dict):
            custom = scan.embedded_metadata.get("custom_data") or None
        files.append(file_entry(mcap_path.name, scan.start_ns, scan.end_ns, scan.count))
        outcomes.append(FileOutcome(mcap_path.name, action, scan.count, scan.problem))
        for cid, channel in scan.channels.items():
            schema = scan.schemas.get(channel.schema_id)
            entry = topics.setdefault(channel.topic, topic_entry(
                channel.topic, schema.name if schema else "", _qos_profiles(channel),
                channel.metadata.get("topic_type_hash", ""), 0, channel.message_encoding))
            entry["message_count"] += scan.counts.get(cid, 0)
    if not files:
        raise BagError(f"{bag}: no .mcap file holds a readable message: "
                       + "; ".join(f"{o.name} {o.problem}" for o in outcomes))
    if custom is not None and not isinstance(custom, dict):
        custom = None
    _atomic_write_text(bag / METADATA_FILE,
                       yaml.safe_dump(rosbag2_metadata(files, list(topics.values()), custom),
                                      sort_keys=False))
    return ReindexReport(bag, outcomes, sum(f["message_count"] for f in files),
                         {t: e["message_count"] for t, e in topics.items()})
