"""rosbag2 bags (MCAP storage, metadata.yaml version 9) without ROS: writer and reader.

A bag is a folder ``<name>/`` holding ``metadata.yaml`` and ``<name>_0.mcap``, ``<name>_1.mcap``
… (rosbag2's split naming). Messages are CDR with ``ros2msg`` schemas from the rosbags ROS 2
Jazzy typestore, so ``ros2 bag info/play``, rosbags and ``mcap`` + ``mcap_ros2`` read them.

The writer uses the ``mcap`` library (rosbags' own writer makes one file per bag and cannot
split). It splits the bag every ``split_duration_s`` (message stamps or wall clock) and, at
every split, rewrites ``metadata.yaml`` atomically (temp file + ``os.replace``) listing the
closed splits, so a killed recorder loses at most its open split. The metadata mirrors what
``rosbags.rosbag2.Writer(version=9, storage_plugin=StoragePlugin.MCAP)`` emits.

The reader wraps ``rosbags.highlevel.AnyReader``; every problem with a bag is a
:class:`BagError` naming the path and the problem.

Why this module is longer than the package's 600-line bound (tests/unit/test_package_layout.py
exempts it by name): the writer, the queued writer the recorder node uses and the reader share
the bag's on-disk contract — the split naming, the metadata.yaml layout and its atomic rewrite,
the per-topic QoS strings and the error type — and keeping them in one file keeps that contract
in one place, so a change to the layout cannot update the writer and miss the reader. Every
function in it is under the 80-line bound.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO, Literal, Self

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapReader
from rosbags.typesys.store import Typestore

from adnode_ros.data.messages import NS_PER_S, jazzy_typestore
from adnode_ros.settings import yaml_problem

ROSBAG2_VERSION = 9
STORAGE_ID = "mcap"
ROS_DISTRO = "jazzy"
SERIALIZATION_FORMAT = "cdr"
SCHEMA_ENCODING = "ros2msg"
MCAP_PROFILE = "ros2"
MCAP_LIBRARY = "adnode_ros (mcap + rosbags Jazzy typestore)"
METADATA_FILE = "metadata.yaml"
METADATA_KEY = "rosbag2_bagfile_information"
MCAP_METADATA_NAME = "rosbag2"
#: Keys of rosbag2_bagfile_information a reader needs besides relative_file_paths.
REQUIRED_METADATA_KEYS = ("version", "storage_identifier", "topics_with_message_count",
                          "duration", "starting_time", "message_count")
#: custom_data key holding the robot name (``diffdrive``, ``quadrotor``, ``msd``).
ROBOT_KEY = "adnode.robot"
#: MCAP chunk size in bytes before compression (the mcap library's default).
CHUNK_SIZE = 1024 * 1024
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}
SplitClock = Literal["stamp", "wall"]


#: Characters of a library's own error text kept in a BagError (a schema parse error quotes the
#: whole message definition).
FOREIGN_ERROR_CHARS = 300


class BagError(ValueError):
    """A bag cannot be written or read; the message names the path and the problem, on one
    line (whitespace from quoted library errors collapsed)."""

    def __init__(self, message: object) -> None:
        super().__init__(" ".join(str(message).split()))


def _brief(err: BaseException) -> str:
    """A library error's text on one line, at most :data:`FOREIGN_ERROR_CHARS` characters."""
    text = " ".join(str(err).split())
    return text if len(text) <= FOREIGN_ERROR_CHARS else text[:FOREIGN_ERROR_CHARS] + " …"


@dataclass
class _Connection:
    """One topic of the bag: its type, ros2msg definition, RIHS01 hash and QoS."""

    topic: str
    msgtype: str
    msgdef: str
    rihs01: str
    qos: list[Qos]
    count: int = 0
    closed_count: int = 0


@dataclass
class _Split:
    """The open ``.mcap`` file of a bag."""

    path: Path
    stream: BinaryIO
    writer: McapWriter
    opened_wall: float
    schema_ids: dict[str, int] = field(default_factory=dict)
    channel_ids: dict[str, int] = field(default_factory=dict)
    topic_counts: dict[str, int] = field(default_factory=dict)
    count: int = 0
    start_ns: int = 2**63 - 1
    end_ns: int = 0


def _time_span(start_ns: int, end_ns: int, count: int) -> tuple[dict, dict]:
    """rosbag2's (starting_time, duration) entries; zeros for an empty span."""
    start = start_ns if count else 0
    return ({"nanoseconds_since_epoch": start},
            {"nanoseconds": max(0, end_ns - start_ns) if count else 0})


def file_entry(name: str, start_ns: int, end_ns: int, count: int) -> dict[str, Any]:
    """One ``files`` entry of rosbag2 metadata: a storage file's name, time span and count."""
    start, duration = _time_span(start_ns, end_ns, count)
    return {"path": name, "starting_time": start, "duration": duration, "message_count": count}


def topic_entry(topic: str, msgtype: str, qos: list[dict[str, Any]], rihs01: str,
                count: int, serialization_format: str = SERIALIZATION_FORMAT) -> dict[str, Any]:
    """One ``topics_with_message_count`` entry (``qos`` as rosbags' ``dump_qos_v9`` gives it)."""
    return {"topic_metadata": {"name": topic, "type": msgtype,
                               "serialization_format": serialization_format,
                               "offered_qos_profiles": qos, "type_description_hash": rihs01},
            "message_count": count}


def rosbag2_metadata(files: Sequence[dict[str, Any]], topics: Sequence[dict[str, Any]],
                     custom_data: dict[str, str] | None) -> dict[str, Any]:
    """The ``metadata.yaml`` document (version 9, as rosbags' writer emits it) of storage
    ``files`` (:func:`file_entry`) holding ``topics`` (:func:`topic_entry`)."""
    count = sum(f["message_count"] for f in files)
    start, duration = _time_span(
        min((f["starting_time"]["nanoseconds_since_epoch"] for f in files), default=0),
        max((f["starting_time"]["nanoseconds_since_epoch"] + f["duration"]["nanoseconds"]
             for f in files), default=0), count)
    return {METADATA_KEY: {
        "version": ROSBAG2_VERSION,
        "storage_identifier": STORAGE_ID,
        "relative_file_paths": [f["path"] for f in files],
        "duration": duration,
        "starting_time": start,
        "message_count": count,
        "topics_with_message_count": list(topics),
        "compression_format": "",
        "compression_mode": "",
        "files": list(files),
        "custom_data": custom_data or None,
        "ros_distro": ROS_DISTRO,
    }}


def _atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temp file, fsync and ``os.replace``."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class _OpenedBag:
    """``with`` opens the bag and closes it, on errors too (what a writer wrote stays a readable
    bag)."""

    def open(self) -> None: ...

    def close(self) -> None: ...

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


class BagWriter(_OpenedBag):
    """Write a rosbag2 bag (MCAP, metadata version 9), optionally split into several files.

    Use as a context manager::

        with BagWriter("bags/run1", robot="diffdrive", split_duration_s=1.0) as bag:
            bag.add_connection("/sim/ground_truth", "nav_msgs/msg/Odometry")
            bag.write("/sim/ground_truth", stamp_ns, odometry_msg)      # typestore object
            bag.write_cdr("/cmd_applied", stamp_ns, rclpy_serialized_bytes)

    Args:
        path: the bag folder to create (must not exist).
        robot: stored in ``custom_data`` as ``adnode.robot`` so readers can check it.
        split_duration_s: start a new ``.mcap`` once the open one spans this long (None: never).
        split_clock: ``"stamp"`` measures the span in message stamps (sim time), ``"wall"`` in
            wall-clock time since the split was opened.
        compression: MCAP chunk compression, ``zstd`` (default), ``lz4`` or ``none``.
        chunk_size: uncompressed MCAP chunk size in bytes.
        typestore: message types for :meth:`write` and the schemas (default ROS 2 Jazzy).
    """

    def __init__(self, path: str | Path, robot: str | None = None, *,
                 split_duration_s: float | None = None, split_clock: SplitClock = "stamp",
                 compression: str = "zstd", chunk_size: int = CHUNK_SIZE,
                 typestore: Typestore | None = None) -> None:
        self.path = Path(path)
        if split_duration_s is not None and not split_duration_s > 0.0:
            raise BagError(f"{self.path}: split_duration_s must be > 0, got {split_duration_s}")
        if split_clock not in ("stamp", "wall"):
            raise BagError(f"{self.path}: split_clock must be 'stamp' or 'wall', "
                           f"got {split_clock!r}")
        if compression not in COMPRESSIONS:
            raise BagError(f"{self.path}: compression must be one of {', '.join(COMPRESSIONS)}, "
                           f"got {compression!r}")
        # (plain attribute assignments after the checks, like sim/wind_fields' winds)
        self.robot = robot
        self.split_duration_s = split_duration_s
        self.split_clock = split_clock
        self.compression = compression
        self.chunk_size = chunk_size
        self.typestore = typestore or jazzy_typestore()
        self._connections: dict[str, _Connection] = {}
        self._files: list[dict[str, Any]] = []
        self._split: _Split | None = None
        self._open = False

    # -- lifecycle -----------------------------------------------------------------------------

    def open(self) -> None:
        """Create the bag folder and an empty ``metadata.yaml``."""
        if self.path.exists():
            raise BagError(f"{self.path}: exists already; a bag is never overwritten")
        self.path.mkdir(parents=True)
        self._open = True
        self._write_metadata()

    def close(self) -> None:
        """Close the open split and write the final ``metadata.yaml``."""
        if not self._open:
            return
        self._close_split()
        self._write_metadata()
        self._open = False

    # -- topics and messages -------------------------------------------------------------------

    def add_connection(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Register ``topic`` with ``msgtype`` (e.g. ``nav_msgs/msg/Odometry``) and its offered
        QoS profiles; the schema comes from the typestore. Re-adding the same pair is a no-op."""
        self._check_open()
        if (known := self._connections.get(topic)) is not None:
            if known.msgtype != msgtype:
                raise BagError(f"{self.path}: topic {topic} is already {known.msgtype}, "
                               f"cannot add it as {msgtype}")
            return
        if msgtype not in self.typestore.types:
            raise BagError(f"{self.path}: unknown message type {msgtype!r} for {topic}")
        msgdef, _ = self.typestore.generate_msgdef(msgtype, ros_version=2)
        conn = _Connection(topic, msgtype, msgdef, self.typestore.hash_rihs01(msgtype),
                           list(qos))
        self._connections[topic] = conn
        if self._split is not None:
            self._register_channel(self._split, conn)

    def write(self, topic: str, stamp_ns: int, msg: Any) -> None:
        """Serialise a typestore message (CDR) and write it at ``stamp_ns`` (the bag's receive
        time, ns)."""
        conn = self._connection(topic)
        got = getattr(msg, "__msgtype__", type(msg).__name__)
        if got != conn.msgtype:
            raise BagError(f"{self.path}: {topic} carries {conn.msgtype}, got a {got} message")
        self.write_cdr(topic, stamp_ns, self.typestore.serialize_cdr(msg, conn.msgtype))

    def write_cdr(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Write already CDR-serialised bytes (e.g. rclpy's ``serialize_message``) at
        ``stamp_ns`` (ns); splits first if the open file spans ``split_duration_s``."""
        conn = self._connection(topic)
        stamp_ns = int(stamp_ns)
        if stamp_ns < 0:
            raise BagError(f"{self.path}: {topic} stamp must be >= 0 ns, got {stamp_ns}")
        if self._split is not None and self._split_due(stamp_ns):
            self.split()
        if self._split is None:
            self._split = self._open_split()
        s = self._split
        s.writer.add_message(channel_id=s.channel_ids[topic], log_time=stamp_ns,
                             publish_time=stamp_ns, data=bytes(data), sequence=conn.count)
        conn.count += 1
        s.topic_counts[topic] = s.topic_counts.get(topic, 0) + 1
        s.count += 1
        s.start_ns, s.end_ns = min(s.start_ns, stamp_ns), max(s.end_ns, stamp_ns)

    def split(self) -> None:
        """Close the open ``.mcap`` (if it holds messages) and rewrite ``metadata.yaml``; the
        next message opens a new file. A recorder may call this from a timer."""
        self._check_open()
        if self._split is not None and self._split.count:
            self._close_split()
            self._write_metadata()

    # -- internals -----------------------------------------------------------------------------

    def _check_open(self) -> None:
        if not self._open:
            raise BagError(f"{self.path}: bag writer is not open (use it as a context manager)")

    def _connection(self, topic: str) -> _Connection:
        self._check_open()
        try:
            return self._connections[topic]
        except KeyError:
            raise BagError(f"{self.path}: topic {topic} was not added "
                           "(call add_connection first)") from None

    def _split_due(self, stamp_ns: int) -> bool:
        if self.split_duration_s is None or not self._split or not self._split.count:
            return False
        if self.split_clock == "wall":
            return time.monotonic() - self._split.opened_wall >= self.split_duration_s
        return stamp_ns - self._split.start_ns >= round(self.split_duration_s * NS_PER_S)

    def _open_split(self) -> _Split:
        path = self.path / f"{self.path.name}_{len(self._files)}.mcap"
        stream = path.open("xb")
        writer = McapWriter(stream, chunk_size=self.chunk_size,
                            compression=COMPRESSIONS[self.compression])
        writer.start(profile=MCAP_PROFILE, library=MCAP_LIBRARY)
        split = _Split(path, stream, writer, time.monotonic())
        for conn in self._connections.values():
            self._register_channel(split, conn)
        return split

    @staticmethod
    def _register_channel(split: _Split, conn: _Connection) -> None:
        """Register ``conn``'s schema (once per type and file) and channel in ``split``."""
        if conn.msgtype not in split.schema_ids:
            split.schema_ids[conn.msgtype] = split.writer.register_schema(
                name=conn.msgtype, encoding=SCHEMA_ENCODING, data=conn.msgdef.encode())
        split.channel_ids[conn.topic] = split.writer.register_channel(
            topic=conn.topic, message_encoding=SERIALIZATION_FORMAT,
            schema_id=split.schema_ids[conn.msgtype],
            metadata={"offered_qos_profiles": yaml.safe_dump(dump_qos_v9(conn.qos)).strip(),
                      "topic_type_hash": conn.rihs01})

    def _close_split(self) -> None:
        s, self._split = self._split, None
        if s is None:
            return
        self._files.append(file_entry(s.path.name, s.start_ns, s.end_ns, s.count))
        for topic, n in s.topic_counts.items():
            self._connections[topic].closed_count += n
        s.writer.add_metadata(MCAP_METADATA_NAME, {
            "serialized_metadata": yaml.safe_dump(self._metadata()[METADATA_KEY],
                                                  sort_keys=False),
            "ROS_DISTRO": ROS_DISTRO})
        s.writer.finish()
        s.stream.flush()
        os.fsync(s.stream.fileno())
        s.stream.close()

    def _metadata(self) -> dict[str, Any]:
        """rosbag2 version-9 metadata of the closed splits (as rosbags' writer emits it)."""
        topics = [topic_entry(c.topic, c.msgtype, dump_qos_v9(c.qos), c.rihs01, c.closed_count)
                  for c in self._connections.values()]
        return rosbag2_metadata(self._files, topics,
                                {ROBOT_KEY: self.robot} if self.robot else None)

    def _write_metadata(self) -> None:
        _atomic_write_text(self.path / METADATA_FILE,
                           yaml.safe_dump(self._metadata(), sort_keys=False))


class QueuedBagWriter:
    """A :class:`BagWriter` written by one thread from a queue (see the module docstring).

    ``put`` never touches the file, so it is safe from any thread (an rclpy callback) and a
    signal cannot interrupt a split half-written; ``close`` drains the queue, closes the last
    split and joins the thread. A failure of the writer thread (a full disk, say) is kept in
    :attr:`error`; ``put`` and ``close`` then raise it as a BagError.

    Args:
        bag: an open BagWriter (its topics added, or added later through :meth:`add_connection`).
        split_every_s: close the open split at least this often, wall s (None: only as the
            BagWriter's own ``split_duration_s`` says, at a write).
    """

    #: How long the thread waits for a message before it checks the split clock, s.
    POLL_S = 0.05

    def __init__(self, bag: BagWriter, split_every_s: float | None = None) -> None:
        if split_every_s is not None and not split_every_s > 0.0:
            raise BagError(f"{bag.path}: split_every_s must be > 0, got {split_every_s}")
        self.bag = bag
        self.split_every_s = split_every_s
        self.error: BaseException | None = None
        #: Messages written per topic (by the writer thread).
        self.written: Counter[str] = Counter()
        #: Splits the wall clock closed.
        self.timed_splits = 0
        self._queue: queue.SimpleQueue[tuple[str, int, bytes] | None] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=f"bag writer {bag.path.name}",
                                        daemon=True)
        self._thread.start()

    @property
    def path(self) -> Path:
        return self.bag.path

    @property
    def pending(self) -> int:
        """Messages queued and not yet written."""
        return self._queue.qsize()

    def add_connection(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """:meth:`BagWriter.add_connection`, serialised with the writer thread."""
        with self._lock:
            self.bag.add_connection(topic, msgtype, qos)

    def put(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Queue one message (CDR bytes at log time ``stamp_ns``, ns) for the writer thread."""
        if self.error is not None:
            raise BagError(f"{self.path}: the bag writer failed: {self.error}")
        if self._closed:
            raise BagError(f"{self.path}: the bag writer is closed")
        self._queue.put((topic, int(stamp_ns), bytes(data)))

    def close(self, timeout: float | None = None) -> None:
        """Write every queued message, close the last split and the final ``metadata.yaml``,
        then join the thread (at most ``timeout`` s; BagError if it is still writing then)."""
        if not self._closed:
            self._closed = True
            self._queue.put(None)
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise BagError(f"{self.path}: the bag writer did not finish within {timeout} s "
                           f"({self.pending} messages queued)")
        if self.error is not None:
            raise BagError(f"{self.path}: the bag writer failed: {self.error}")

    def _run(self) -> None:
        next_split = time.monotonic() + (self.split_every_s or float("inf"))
        try:
            while True:
                try:
                    item = self._queue.get(timeout=self.POLL_S)
                except queue.Empty:
                    item = ()
                if item is None:
                    break
                with self._lock:
                    if item:
                        topic, stamp_ns, data = item
                        self.bag.write_cdr(topic, stamp_ns, data)
                        self.written[topic] += 1
                    if time.monotonic() >= next_split:
                        self.bag.split()
                        self.timed_splits += 1
                        next_split = time.monotonic() + self.split_every_s
        except BaseException as exc:   # kept for put / close; what was closed stays readable
            self.error = exc
        finally:
            with self._lock:
                try:
                    self.bag.close()
                except BaseException as exc:
                    self.error = self.error or exc


# ---------------------------------------------------------------------------------------------
# reading


@dataclass(frozen=True)
class TopicInfo:
    """A topic of a bag: its message type and message count."""

    msgtype: str
    count: int


#: What rosbags may raise on a damaged or foreign file: ReaderError / AnyReaderError, but also
#: zstd / lz4 errors, struct.error, KeyError, TypeError … from the storage layer; all of them
#: become a BagError naming the bag.
_READ_ERRORS = (Exception,)


class BagReader(_OpenedBag):
    """Read a rosbag2 bag folder with rosbags' ``AnyReader``; every failure is a BagError.

    Use as a context manager::

        with BagReader("bags/run1") as bag:
            bag.require("/cmd_applied", "geometry_msgs/msg/TwistStamped")
            for topic, stamp_ns, msg in bag.messages(["/sim/ground_truth"]):
                ...

    ``stamp_ns`` is the bag (receive) time; message header stamps are the message's own.
    """

    def __init__(self, path: str | Path, typestore: Typestore | None = None) -> None:
        self.path = Path(path)
        self.typestore = typestore or jazzy_typestore()
        self._reader: AnyReader | None = None
        self._metadata: dict[str, Any] = {}

    def open(self) -> None:
        """Check the folder and metadata, then open every ``.mcap`` (BagError on failure)."""
        self._metadata = self._read_metadata()
        reader = AnyReader([self.path], default_typestore=self.typestore)
        try:
            reader.open()
        except _READ_ERRORS as err:
            raise BagError(f"{self.path}: cannot open the bag: {self._storage_problem(err)}"
                           ) from None
        self._reader = reader

    def close(self) -> None:
        """Close the bag."""
        reader, self._reader = self._reader, None
        if reader is not None:
            reader.close()

    # -- what is in the bag --------------------------------------------------------------------

    @property
    def reader(self) -> AnyReader:
        """The open rosbags ``AnyReader``."""
        if self._reader is None:
            raise BagError(f"{self.path}: bag reader is not open (use it as a context manager)")
        return self._reader

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Topic name -> (message type, message count)."""
        return {name: TopicInfo(t.msgtype or "", t.msgcount)
                for name, t in self.reader.topics.items()}

    @property
    def robot(self) -> str | None:
        """The robot named in ``custom_data`` (``adnode.robot``), if any."""
        custom = self._metadata.get("custom_data") or {}
        return custom.get(ROBOT_KEY)

    def info(self) -> dict[str, Any]:
        """Summary for ``adnode bag info``: path, storage, robot, files (name, bytes), message
        count, start / end stamps (ns), duration (s) and topics (type, count)."""
        r = self.reader
        count = r.message_count
        start, end = (r.start_time, r.end_time - 1) if count else (0, 0)
        return {
            "path": str(self.path),
            "version": self._metadata.get("version"),
            "storage": self._metadata.get("storage_identifier"),
            "ros_distro": self._metadata.get("ros_distro"),
            "robot": self.robot,
            "files": [{"path": name, "bytes": (self.path / name).stat().st_size}
                      for name in self._metadata.get("relative_file_paths", [])],
            "message_count": count,
            "start_ns": start,
            "end_ns": end,
            "duration_s": (end - start) / NS_PER_S,
            "topics": {name: {"type": t.msgtype, "count": t.count}
                       for name, t in sorted(self.topics.items())},
        }

    def require(self, topic: str, msgtype: str) -> None:
        """BagError unless ``topic`` is in the bag with type ``msgtype``."""
        topics = self.topics
        if topic not in topics:
            raise BagError(f"{self.path}: required topic {topic} ({msgtype}) is missing; "
                           f"the bag has {', '.join(sorted(topics)) or 'no topics'}")
        if topics[topic].msgtype != msgtype:
            raise BagError(f"{self.path}: topic {topic} is recorded as "
                           f"{topics[topic].msgtype}, expected {msgtype}")

    # -- messages ------------------------------------------------------------------------------

    def raw_messages(self, topics: Sequence[str] | None = None
                     ) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, msgtype, stamp_ns, CDR bytes) in bag-time order, for ``topics`` (all if
        None)."""
        r = self.reader
        conns = [c for c in r.connections if topics is None or c.topic in topics]
        try:
            for conn, stamp_ns, data in r.messages(connections=conns):
                yield conn.topic, conn.msgtype, stamp_ns, data
        except _READ_ERRORS as err:
            raise BagError(f"{self.path}: cannot read messages: {self._storage_problem(err)}"
                           ) from None

    def messages(self, topics: Sequence[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """(topic, stamp_ns, message) in bag-time order, deserialised with the bag's own
        schemas, for ``topics`` (all if None)."""
        for topic, msgtype, stamp_ns, data in self.raw_messages(topics):
            try:
                msg = self.reader.deserialize(data, msgtype)
            except _READ_ERRORS as err:
                raise BagError(f"{self.path}: cannot decode a {msgtype} message on {topic} "
                               f"at {stamp_ns} ns: {_brief(err)}") from None
            yield topic, stamp_ns, msg

    # -- checks --------------------------------------------------------------------------------

    def _read_metadata(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` of ``metadata.yaml``, checked for the keys and
        files a reader needs."""
        if not self.path.is_dir():
            what = "is a file, not a bag folder" if self.path.exists() else "does not exist"
            raise BagError(f"{self.path}: {what} (a bag is a folder with {METADATA_FILE})")
        meta_path = self.path / METADATA_FILE
        if not meta_path.is_file():
            raise BagError(f"{self.path}: no {METADATA_FILE}; not a rosbag2 bag "
                           "(an unfinished recording may be recovered with `adnode bag reindex`)")
        try:
            info = yaml.safe_load(meta_path.read_text(encoding="utf-8"))[METADATA_KEY]
            files = [str(f) for f in info["relative_file_paths"]]
        except (yaml.YAMLError, OSError, UnicodeDecodeError, TypeError, KeyError) as err:
            what = yaml_problem(err) if isinstance(err, yaml.YAMLError) else err
            raise BagError(f"{meta_path}: malformed rosbag2 metadata "
                           f"({type(err).__name__}: {what})") from None
        if absent := [k for k in REQUIRED_METADATA_KEYS if k not in info]:
            raise BagError(f"{meta_path}: malformed rosbag2 metadata, missing "
                           f"{', '.join(absent)}")
        if missing := [f for f in files if not (self.path / f).is_file()]:
            raise BagError(f"{self.path}: storage file(s) listed in {METADATA_FILE} are "
                           f"missing: {', '.join(missing)}")
        return info

    def _storage_problem(self, err: BaseException) -> str:
        """Describe ``err``, naming the first ``.mcap`` that rosbags cannot open on its own."""
        for name in self._metadata.get("relative_file_paths", []):
            storage = McapReader(self.path / name)
            try:
                storage.open()
            except _READ_ERRORS as file_err:
                if "profile" in str(file_err).lower():
                    return f"{name} is not a ROS 2 MCAP ({_brief(file_err)})"
                return (f"{name} is truncated or corrupt ({_brief(file_err)}); "
                        "`adnode bag reindex` may recover it")
            storage.close()
        return f"{type(err).__name__}: {_brief(err)}"
