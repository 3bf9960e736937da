"""BagWriter: a rosbag2 bag directory with one chunked MCAP file (profile ros2, ros2msg schemas, cdr).

Chunks are finished when they exceed ``chunk_size`` and on every :meth:`BagWriter.flush`
(the recorder calls it periodically): a process killed hard leaves a file that is readable up
to its last finished chunk (``rcm-bag-repair`` then adds the summary and metadata.yaml).
:meth:`BagWriter.close` writes the summary, the footer and metadata.yaml.

:meth:`BagWriter.write_counts` (the recorder calls it after every take, i.e. far more often than
it flushes) overwrites ``<bag_dir>/recorder_counts.json`` with the messages written so far per
topic, one JSON object ``{"counts": {topic: n}}``. After a hard kill, ``rcm-bag-repair`` compares
it with what it recovered and prints how many messages of each topic were received but lost.
It is written in place with one ``pwrite`` and never shrinks, so it always holds the whole JSON of
some take (a single write below one page cannot be torn by a kill); :meth:`BagWriter.close`
removes it: a finished bag is a plain rosbag2 bag directory.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from rcm_surgery.recording.errors import BagError
from rcm_surgery.recording.metadata import FileStats, TopicRecord, bag_information, dump_information, write_metadata
from rcm_surgery.recording.msgdefs import message_definition, type_description_hash
from rcm_surgery.recording.qos import dump_qos, normalize_qos

COMPRESSIONS = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
LIBRARY = f"rcm_surgery recorder; {LIBRARY_IDENTIFIER}"
COUNTS_FILE = "recorder_counts.json"  # messages written per topic while recording (module docstring)


def create_bag_directory(bag_dir: str | os.PathLike) -> Path:
    """Create ``bag_dir`` (and its parents); refuse an existing path so that no bag is ever overwritten."""
    path = Path(bag_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        path.mkdir()
    except FileExistsError as exc:
        raise BagError(f"refusing to overwrite {path}: it already exists (choose another output)") from exc
    except OSError as exc:
        raise BagError(f"cannot create output {path}: {exc}") from exc
    return path


@dataclass
class _Channel:
    id: int
    record: TopicRecord


class McapBagFile:
    """One MCAP storage file: schemas per type, channels per topic with rosbag2's channel metadata."""

    def __init__(self, path: Path, chunk_size: int, compression: str, library: str = LIBRARY):
        if compression not in COMPRESSIONS:
            raise BagError(f"unknown compression {compression!r}: use one of {sorted(COMPRESSIONS)}")
        self.path = path
        self.stream = open(path, "xb")  # noqa: SIM115 - closed in finish(); "x": never overwrite
        self.writer = Writer(self.stream, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
        self.writer.start(profile="ros2", library=library)
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, _Channel] = {}
        self.start_ns: int | None = None
        self.end_ns = 0
        self.message_count = 0
        self.finished = False

    def add_topic(self, record: TopicRecord, definition: str | None = None) -> TopicRecord:
        if record.name in self.channels:
            return self.channels[record.name].record
        schema_id = self.schemas.get(record.type)
        if schema_id is None:
            text = definition if definition is not None else message_definition(record.type)
            schema_id = self.writer.register_schema(record.type, "ros2msg", text.encode("utf-8"))
            self.schemas[record.type] = schema_id
        record.offered_qos_profiles = [normalize_qos(p) for p in record.offered_qos_profiles]
        metadata = {
            "offered_qos_profiles": dump_qos(record.offered_qos_profiles),
            "topic_type_hash": record.type_description_hash,
        }
        channel_id = self.writer.register_channel(record.name, record.serialization_format, schema_id, metadata)
        self.channels[record.name] = _Channel(channel_id, record)
        return record

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int, sequence: int = 0) -> None:
        channel = self.channels[topic]
        self.writer.add_message(channel.id, log_time, data, publish_time, sequence & 0xFFFFFFFF)
        channel.record.message_count += 1
        self.message_count += 1
        self.start_ns = log_time if self.start_ns is None else min(self.start_ns, log_time)
        self.end_ns = max(self.end_ns, log_time)

    def flush(self) -> None:
        if not self.finished:
            self.writer.flush()

    def stats(self, relative_to: Path) -> FileStats:
        return FileStats(os.path.relpath(self.path, relative_to), self.message_count, self.start_ns or 0, self.end_ns)

    def finish(self, information: dict[str, Any] | None = None) -> None:
        """Summary and footer; ``information`` goes into the "rosbag2" metadata record like rosbag2 does."""
        if self.finished:
            return
        self.writer.flush()
        if information is not None:
            self.writer.add_metadata("rosbag2", {"serialized_metadata": dump_information(information)})
        self.writer.finish()
        self.stream.close()
        self.finished = True


class BagWriter:
    """A bag directory being recorded: ``<bag_dir>/<name>_0.mcap`` and, on close, ``metadata.yaml``."""

    def __init__(self, bag_dir: str | os.PathLike, chunk_size: int = 1 << 20, compression: str = "none"):
        if compression not in COMPRESSIONS:
            raise BagError(f"unknown compression {compression!r}: use one of {sorted(COMPRESSIONS)}")
        self.bag_dir = create_bag_directory(bag_dir)
        self.file = McapBagFile(self.bag_dir / f"{self.bag_dir.name}_0.mcap", chunk_size, compression)
        self.closed = False
        self._counts_fd: int | None = None
        self._counts_size = 0  # bytes of the last counts written (the file never shrinks)
        self._counted = 0  # messages written when the counts were last written

    @property
    def topics(self) -> dict[str, TopicRecord]:
        return {name: channel.record for name, channel in self.file.channels.items()}

    def add_topic(
        self,
        name: str,
        type_name: str,
        offered_qos_profiles: Sequence[dict[str, Any]],
        type_hash: str | None = None,
        definition: str | None = None,
    ) -> TopicRecord:
        """Register a topic (schema + channel); hash and definition default to the installed interface files."""
        if type_hash is None:
            type_hash = type_description_hash(type_name)
        record = TopicRecord(name, type_name, list(offered_qos_profiles), type_hash)
        return self.file.add_topic(record, definition)

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None, sequence: int = 0) -> None:
        """Append one serialized (CDR) message; times in ns (publish time defaults to the log time)."""
        self.file.write(topic, data, log_time, log_time if publish_time is None else publish_time, sequence)

    def flush(self) -> None:
        """Finish the open chunk and hand everything to the OS (survives a SIGKILL of this process)."""
        self.file.flush()

    def write_counts(self) -> None:
        """Overwrite COUNTS_FILE with the messages written so far per topic (nothing if none came since)."""
        if self.closed or self.file.message_count == self._counted:
            return
        if self._counts_fd is None:
            self._counts_fd = os.open(self.bag_dir / COUNTS_FILE, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        counts = {name: record.message_count for name, record in self.topics.items()}
        data = json.dumps({"counts": counts}, sort_keys=True).encode("ascii").ljust(self._counts_size)
        os.pwrite(self._counts_fd, data, 0)  # one write: a kill leaves the old or the new counts, whole
        self._counts_size = len(data)
        self._counted = self.file.message_count

    def information(self) -> dict[str, Any]:
        return bag_information(list(self.topics.values()), [self.file.stats(self.bag_dir)])

    def close(self) -> dict[str, Any]:
        """Finish the MCAP file and write metadata.yaml; returns the metadata information. Idempotent."""
        information = self.information()
        if not self.closed:
            self.file.finish(information)
            write_metadata(self.bag_dir, information)
            self.closed = True
            if self._counts_fd is not None:
                os.close(self._counts_fd)
                self._counts_fd = None
                (self.bag_dir / COUNTS_FILE).unlink(missing_ok=True)
        return information


def read_counts(bag_dir: str | os.PathLike) -> dict[str, int] | None:
    """The per-topic counts of COUNTS_FILE in ``bag_dir``; None if there is none or it cannot be read."""
    try:
        counts = json.loads((Path(bag_dir) / COUNTS_FILE).read_bytes())["counts"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not isinstance(counts, dict):
        return None
    return {str(name): int(n) for name, n in counts.items() if isinstance(n, int)}
