"""rcm-bag-repair: make a killed recording readable by ``ros2 bag`` and rosbags again.

A recorder killed hard (SIGKILL, power loss) leaves an MCAP file without summary and footer
(possibly ending in half a chunk) and no or a stale metadata.yaml. The repair:

1. scans every MCAP file of the bag and recovers all complete chunks (:func:`scan_mcap`);
2. if a file is not finished, writes a finished copy (summary, footer, "rosbag2" metadata
   record) and keeps the original beside it as ``<name>.mcap.truncated``;
3. rebuilds metadata.yaml from the recovered files (an old one is kept as
   ``metadata.yaml.stale`` if it differed);
4. if the recorder's ``recorder_counts.json`` is there (see recording.writer), reports per
   topic how many messages the recorder had written but the bag lost (``lost: N``): those
   after its last flush and those of corrupt chunks.

A damaged record (bytes flipped, garbage length) ends the recovery at the last good record
before it; a chunk whose CRC or decompression fails is skipped. Neither is an error: the
exit status is 0 whenever a finished bag could be written.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.records import Channel, Message, Schema

from rcm_surgery.recording.errors import BagError
from rcm_surgery.recording.metadata import (
    METADATA_FILE,
    FileStats,
    TopicRecord,
    bag_information,
    dump_information,
    read_metadata,
    write_metadata,
)
from rcm_surgery.recording.reader import ScanResult, channel_record, is_finished, mcap_files, scan_mcap
from rcm_surgery.recording.writer import COUNTS_FILE, McapBagFile, read_counts

REPAIR_LIBRARY = "rcm_surgery rcm-bag-repair"


@dataclass
class FileRepair:
    path: Path
    was_finished: bool
    scan: ScanResult
    backup: Path | None = None  # the original, if the file was rewritten


@dataclass
class RepairReport:
    """What a repair found and did."""

    bag_dir: Path | None
    files: list[FileRepair] = field(default_factory=list)
    topics: list[TopicRecord] = field(default_factory=list)
    metadata_written: bool = False
    stale_metadata: Path | None = None
    written: dict[str, int] | None = None  # the recorder's counts (COUNTS_FILE), None if there are none

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics)

    @property
    def lost(self) -> dict[str, int] | None:
        """Per topic, messages the recorder had written that the repaired bag does not hold (None: unknown)."""
        if self.written is None:
            return None
        recovered = {t.name: t.message_count for t in self.topics}
        names = sorted(set(recovered) | set(self.written))
        return {name: max(0, self.written.get(name, 0) - recovered.get(name, 0)) for name in names}

    def format(self) -> str:
        lines = []
        for item in self.files:
            scan = item.scan
            state = "finished" if item.was_finished else f"unfinished ({scan.problem})"
            lines.append(f"{item.path}: {state}; {scan.chunks} chunks, {scan.message_count} messages recovered")
            discarded = scan.size - scan.good_bytes
            if not item.was_finished:
                lines.append(f"  kept everything up to byte {scan.good_bytes}, discarded {discarded} trailing bytes")
            if scan.bad_chunks:
                lines.append(f"  skipped {scan.bad_chunks} corrupt chunk(s) (CRC or decompression failed)")
            if item.backup is not None:
                lines.append(f"  rewrote a finished copy; original kept as {item.backup}")
        if self.stale_metadata is not None:
            lines.append(f"previous metadata kept as {self.stale_metadata}")
        if self.bag_dir is not None:
            state = "wrote" if self.metadata_written else "up to date:"
            lines.append(f"{state} {self.bag_dir / METADATA_FILE}")
        lines.append(f"recovered {self.message_count} messages on {len(self.topics)} topics:")
        lost = self.lost
        types = {t.name: t.type for t in self.topics}
        recovered = {t.name: t.message_count for t in self.topics}
        for name in sorted(set(recovered) | set(lost or {})):
            line = f"  {name} [{types.get(name, 'channel lost')}]: {recovered.get(name, 0)}"
            lines.append(line if lost is None else f"{line}, lost: {lost[name]}")
        if lost is not None:
            lines.append(
                f"lost {sum(lost.values())} messages the recorder had written (its {COUNTS_FILE}; "
                "not counted: its last take period before the kill)"
            )
        elif any(not item.was_finished for item in self.files):
            lines.append(f"lost: unknown (no readable {COUNTS_FILE} in the bag directory)")
        return "\n".join(lines)


def _rewrite(path: Path) -> tuple[ScanResult, Path]:
    """Copy every recoverable record of ``path`` into a finished MCAP; returns the scan and the backup path."""
    temporary = path.with_name(path.name + ".repairing")
    if temporary.exists():
        temporary.unlink()  # left by an interrupted earlier repair
    out = McapBagFile(temporary, chunk_size=1 << 20, compression="zstd", library=REPAIR_LIBRARY)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}

    def copy(record: Schema | Channel | Message) -> None:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            schema = schemas.get(record.schema_id)
            if schema is None:
                return  # untyped channel (not written by rosbag2 or BagWriter): nothing could decode it
            channels[record.id] = record
            out.add_topic(channel_record(record, schema), schema.data.decode("utf-8"))
        elif record.channel_id in channels:
            topic = channels[record.channel_id].topic
            out.write(topic, record.data, record.log_time, record.publish_time, record.sequence)

    try:
        scan = scan_mcap(path, copy)
        topics = [c.record for c in out.channels.values()]
        out.finish(bag_information(topics, [out.stats(path.parent)]))
    except BaseException:
        out.stream.close()
        temporary.unlink(missing_ok=True)
        raise
    backup = path.with_name(path.name + ".truncated")
    os.replace(path, backup)
    os.replace(temporary, path)
    return scan, backup


def _same_metadata(bag_dir: Path, information: dict) -> bool:
    """True if metadata.yaml already says what ``information`` says (ros_distro aside)."""
    try:
        old = dict(read_metadata(bag_dir))
    except BagError:
        return False
    new = yaml.safe_load(dump_information(information))
    old.pop("ros_distro", None)
    new.pop("ros_distro", None)
    return old == new


def repair_bag(path: str | os.PathLike) -> RepairReport:
    """Repair a bag directory (or a bare .mcap file: no metadata.yaml then) in place."""
    bag_dir, files = mcap_files(path)
    report = RepairReport(bag_dir=bag_dir)
    topics: dict[str, TopicRecord] = {}
    stats: list[FileStats] = []
    for file in files:
        if is_finished(file):
            item = FileRepair(file, True, scan_mcap(file))
            scan = item.scan
        else:
            rewritten, backup = _rewrite(file)
            item = FileRepair(file, False, rewritten, backup)
            scan = scan_mcap(file)  # the finished copy: what readers will see
        report.files.append(item)
        for channel_id, channel in scan.channels.items():
            count = scan.message_counts.get(channel_id, 0)
            record = topics.get(channel.topic)
            if record is None:
                topics[channel.topic] = channel_record(channel, scan.schemas.get(channel.schema_id), count)
            else:
                record.message_count += count
        relative = file.name if bag_dir is None else os.path.relpath(file, bag_dir)
        stats.append(FileStats(relative, scan.message_count, scan.start_ns or 0, scan.end_ns))
    report.topics = list(topics.values())
    if bag_dir is not None:
        report.written = read_counts(bag_dir)
        information = bag_information(report.topics, stats)
        old = bag_dir / METADATA_FILE
        if old.is_file() and not _same_metadata(bag_dir, information):
            report.stale_metadata = old.with_name(METADATA_FILE + ".stale")
            os.replace(old, report.stale_metadata)
        if not old.is_file():
            write_metadata(bag_dir, information)
            report.metadata_written = True
    return report


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="rcm-bag-repair",
        description="Recover a recording whose recorder was killed: finish its MCAP file(s) and rebuild "
        "metadata.yaml. Not for a recording in progress.",
    )
    parser.add_argument("bag", help="bag directory (or a bare .mcap file)")
    options = parser.parse_args(argv)
    try:
        report = repair_bag(options.bag)
    except (BagError, OSError) as exc:
        print(f"rcm-bag-repair: error: {exc}", file=sys.stderr)
        return 2
    print(report.format())
    return 0


if __name__ == "__main__":
    sys.exit(main())
