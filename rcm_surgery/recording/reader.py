"""Reading bags: :class:`BagReader` for finished bags, :func:`scan_mcap` for whatever a killed writer left.

A finished MCAP has a summary (schemas, channels, statistics, chunk indexes) and a footer;
BagReader reads it through the mcap library's seeking reader in log-time order. A file whose
writer was killed has neither: scan_mcap reads it record by record with the mcap library's
stream reader and stops at the first incomplete record, skipping chunks whose CRC fails.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from zstandard import ZstdError

from rcm_surgery.recording.errors import BagError
from rcm_surgery.recording.metadata import METADATA_FILE, TopicRecord, read_metadata, topics_of
from rcm_surgery.recording.qos import parse_qos

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_AND_MAGIC = 1 + 8 + 8 + 8 + 4 + len(MAGIC)
# What a damaged tail raises inside the mcap library (short reads, garbage lengths, bad compression):
# bytes flipped inside a chunk make zstandard raise its ZstdError, lz4 a RuntimeError, a garbage
# 64-bit length an OverflowError (all found by flipping bytes of a chunk, test_bag_repair.py).
_DAMAGE = (
    McapError,
    EOFError,
    struct.error,
    ValueError,
    KeyError,
    IndexError,
    MemoryError,
    OverflowError,
    RuntimeError,
    ZstdError,
)


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes
    sequence: int = 0


def mcap_files(path: str | os.PathLike) -> tuple[Path | None, list[Path]]:
    """(bag directory or None, its MCAP files) of a bag directory or a bare .mcap file."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"bag {path} does not exist")
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"{path} is not an .mcap file or a bag directory")
        return None, [path]
    if (path / METADATA_FILE).is_file():
        try:
            listed = [path / Path(p).name for p in read_metadata(path).get("relative_file_paths", [])]
        except BagError:
            listed = []
        if listed and all(p.is_file() for p in listed):
            return path, listed
    found = sorted(path.glob("*.mcap"))
    if not found:
        raise BagError(f"bag directory {path} holds no .mcap file")
    return path, found


def is_finished(path: str | os.PathLike) -> bool:
    """True if the file ends with an MCAP footer whose summary the mcap library can read."""
    path = Path(path)
    try:
        if path.stat().st_size < 2 * len(MAGIC) + _FOOTER_AND_MAGIC:
            return False
        with open(path, "rb") as handle:
            handle.seek(-len(MAGIC), os.SEEK_END)
            if handle.read() != MAGIC:
                return False
            handle.seek(0)
            return make_reader(handle).get_summary() is not None
    except (OSError, *_DAMAGE):
        return False


@dataclass
class ScanResult:
    """What a linear read of an MCAP file found."""

    path: Path
    size: int = 0
    good_bytes: int = 0  # offset after the last complete record
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    message_counts: dict[int, int] = field(default_factory=dict)  # channel id -> messages
    start_ns: int | None = None
    end_ns: int = 0
    chunks: int = 0
    bad_chunks: int = 0
    finished: bool = False  # footer reached
    problem: str = ""  # why the scan stopped early, "" if it read to the footer

    @property
    def message_count(self) -> int:
        return sum(self.message_counts.values())


def scan_mcap(
    path: str | os.PathLike, on_record: Callable[[Schema | Channel | Message], None] | None = None
) -> ScanResult:
    """Read every complete record of an MCAP file, finished or not; ``on_record`` sees schemas, channels, messages.

    Records are delivered in file order; a schema/channel always before the first message that
    uses it (the writer puts them into the chunk that first needs them).
    """
    path = Path(path)
    result = ScanResult(path=path, size=path.stat().st_size)
    with open(path, "rb") as handle:
        reader = StreamReader(handle, emit_chunks=True, record_size_limit=max(result.size, 1 << 20))
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except EndOfFile:
                if result.good_bytes < result.size:
                    result.problem = f"incomplete record after byte {result.good_bytes}"
                break  # else: the file ends after a complete record (no footer: set below)
            except _DAMAGE as exc:
                result.problem = f"incomplete or damaged record after byte {result.good_bytes} ({type(exc).__name__})"
                break
            result.good_bytes = handle.tell()
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except _DAMAGE:
                    result.bad_chunks += 1
                    continue
                result.chunks += 1
                for item in inner:
                    _take(result, item, on_record)
            elif isinstance(record, Footer):
                result.finished = True
            else:
                _take(result, record, on_record)
    if not result.finished and not result.problem:
        result.problem = "no footer"
    return result


def _take(result: ScanResult, record: object, on_record: Callable | None) -> None:
    if isinstance(record, Schema):
        if record.id in result.schemas:
            return
        result.schemas[record.id] = record
    elif isinstance(record, Channel):
        if record.id in result.channels:
            return
        result.channels[record.id] = record
    elif isinstance(record, Message):
        if record.channel_id not in result.channels:
            return  # its channel record was lost: nothing can decode it
        result.message_counts[record.channel_id] = result.message_counts.get(record.channel_id, 0) + 1
        result.start_ns = record.log_time if result.start_ns is None else min(result.start_ns, record.log_time)
        result.end_ns = max(result.end_ns, record.log_time)
    else:
        return
    if on_record is not None:
        on_record(record)


def channel_record(channel: Channel, schema: Schema | None, message_count: int = 0) -> TopicRecord:
    """The TopicRecord of an MCAP channel written by rosbag2 (or by BagWriter)."""
    return TopicRecord(
        name=channel.topic,
        type=schema.name if schema is not None else "",
        offered_qos_profiles=parse_qos(channel.metadata.get("offered_qos_profiles", "")),
        type_description_hash=channel.metadata.get("topic_type_hash", ""),
        serialization_format=channel.message_encoding,
        message_count=message_count,
    )


class BagReader:
    """A finished bag (directory or bare .mcap): its topics and its messages in log-time order."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.bag_dir, self.files = mcap_files(self.path)
        unfinished = [f for f in self.files if not is_finished(f)]
        if unfinished:
            raise BagError(
                f"{unfinished[0]} is not a finished MCAP file (was the recorder killed?): "
                f"run `rcm-bag-repair {self.bag_dir or unfinished[0]}` first"
            )
        self.topics: dict[str, TopicRecord] = {}
        self.start_ns: int | None = None
        self.end_ns = 0
        for file in self.files:
            self._read_summary(file)
        if self.bag_dir is not None and (self.bag_dir / METADATA_FILE).is_file():
            self._merge_metadata(read_metadata(self.bag_dir))

    def _read_summary(self, file: Path) -> None:
        with open(file, "rb") as handle:
            summary = make_reader(handle).get_summary()
        counts = dict(summary.statistics.channel_message_counts) if summary.statistics else {}
        for channel in summary.channels.values():
            record = channel_record(channel, summary.schemas.get(channel.schema_id), counts.get(channel.id, 0))
            known = self.topics.get(record.name)
            if known is None:
                self.topics[record.name] = record
            else:
                known.message_count += record.message_count
        if summary.statistics and summary.statistics.message_count:
            start = summary.statistics.message_start_time
            self.start_ns = start if self.start_ns is None else min(self.start_ns, start)
            self.end_ns = max(self.end_ns, summary.statistics.message_end_time)

    def _merge_metadata(self, information: dict) -> None:
        # metadata.yaml's QoS wins where the MCAP channel has none (bags of other writers).
        for record in topics_of(information):
            known = self.topics.get(record.name)
            if known is not None and not known.offered_qos_profiles:
                known.offered_qos_profiles = record.offered_qos_profiles

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all if None) in log-time order (file order among equal times)."""
        wanted = None if topics is None else list(topics)
        if wanted is not None and not wanted:
            return
        for file in self.files:  # rosbag2 splits files in time order
            with open(file, "rb") as handle:
                reader = make_reader(handle)
                for schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=True):
                    yield BagMessage(
                        topic=channel.topic,
                        type=schema.name if schema is not None else "",
                        log_time=message.log_time,
                        publish_time=message.publish_time,
                        data=message.data,
                        sequence=message.sequence,
                    )
