"""A recording killed hard is recovered by rcm-bag-repair up to its last flushed chunk."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from rcm_surgery.recording import BagWriter, repair_bag, scan_mcap
from rcm_surgery.recording.reader import BagReader, is_finished
from rcm_surgery.recording.repair import main as repair_main
from rcm_surgery.recording.writer import COUNTS_FILE
from recording_support import TYPESTORE, Spinner, cdr, read_bag, remove_stale_segments, ros_context, shm_segments
from ros_helpers import node_command, processes, ros_env, wait_for

REPAIR = str(Path(sys.executable).parent / "rcm-bag-repair")
JS = "sensor_msgs/msg/JointState"


def _joint_bytes(i: int) -> bytes:
    types = TYPESTORE.types
    header = types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=i, nanosec=0), frame_id="b")
    msg = types[JS](
        header=header, name=["a"], position=np.array([float(i)]), velocity=np.array([]), effort=np.array([])
    )
    return cdr(msg, JS)


def _write_bag(path: Path, count: int, flush_every: int, compression: str = "zstd") -> None:
    writer = BagWriter(path, chunk_size=1 << 24, compression=compression)
    writer.add_topic("/js", JS, [{"reliability": "reliable", "durability": "volatile"}])
    for i in range(count):
        writer.write("/js", _joint_bytes(i), 10**9 + i * 10**7)
        if (i + 1) % flush_every == 0:
            writer.flush()
    writer.close()


@pytest.mark.parametrize(("cut", "recovered"), [("index", 500), ("chunk", 400), ("header", 400)])
def test_truncated_file_is_recovered_to_its_last_complete_chunk(tmp_path, cut, recovered):
    finished = tmp_path / "finished"
    _write_bag(finished, count=500, flush_every=100)  # 5 chunks of 100 messages
    data = (finished / "finished_0.mcap").read_bytes()
    with open(finished / "finished_0.mcap", "rb") as handle:
        last = make_reader(handle).get_summary().chunk_indexes[-1]
    end = {
        "index": last.chunk_start_offset + last.chunk_length + 5,  # inside the last chunk's message index
        "chunk": last.chunk_start_offset + last.chunk_length // 2,  # inside the last chunk
        "header": last.chunk_start_offset + 3,  # inside the last chunk's record header
    }[cut]
    bag = tmp_path / "killed"
    bag.mkdir()
    (bag / "killed_0.mcap").write_bytes(data[:end])
    assert not is_finished(bag / "killed_0.mcap")

    report = repair_bag(bag)
    counts, _, messages = read_bag(bag)
    positions = [float(m.position[0]) for _, m, _ in messages["/js"]]
    assert positions == list(range(recovered))  # a prefix, in order, no gaps
    assert counts["/js"] == report.message_count == recovered
    assert report.files[0].scan.size - report.files[0].scan.good_bytes > 0
    assert (bag / "killed_0.mcap.truncated").is_file() and is_finished(bag / "killed_0.mcap")
    assert BagReader(bag).message_count == recovered


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
@pytest.mark.parametrize("damage", ["middle", "tail", "length"])
def test_corrupted_last_chunk_is_dropped_and_counted_as_lost(tmp_path, capsys, compression, damage):
    """Bytes flipped inside the last chunk of a killed recording (not a truncation): the repair keeps
    the chunks before it, exits 0, says what it dropped and, from the recorder's counts, what was lost."""
    finished = tmp_path / "finished"
    _write_bag(finished, count=500, flush_every=100, compression=compression)  # 5 chunks of 100 messages
    data = bytearray((finished / "finished_0.mcap").read_bytes())
    with open(finished / "finished_0.mcap", "rb") as handle:
        last = make_reader(handle).get_summary().chunk_indexes[-1]
    start = last.chunk_start_offset
    if damage in ("middle", "tail"):  # inside the (compressed) records: the CRC or the decompression fails
        at = start + last.chunk_length // 2 if damage == "middle" else start + last.chunk_length - 10  # zstd's checksum
        data[at : at + 8] = bytes(b ^ 0xA5 for b in data[at : at + 8])
    else:  # the 64-bit length of the chunk's records (after opcode, length, times, size, CRC, compression)
        at = start + 1 + 8 + 8 + 8 + 8 + 4 + 4 + len(last.compression)
        data[at : at + 8] = bytes(b ^ 0xA5 for b in data[at : at + 8])
    bag = tmp_path / "killed"
    bag.mkdir()
    # As the recorder leaves it: no summary or footer, and its message counts (recorder_counts.json).
    end = start + last.chunk_length + last.message_index_length
    (bag / "killed_0.mcap").write_bytes(data[:end])
    (bag / COUNTS_FILE).write_text(json.dumps({"counts": {"/js": 500}}))

    assert repair_main([str(bag)]) == 0
    out = capsys.readouterr().out
    print(out)
    counts, _, messages = read_bag(bag)
    assert [float(m.position[0]) for _, m, _ in messages["/js"]] == list(range(400))  # the 4 good chunks
    assert counts["/js"] == 400
    assert "4 chunks, 400 messages recovered" in out
    assert "  /js [sensor_msgs/msg/JointState]: 400, lost: 100" in out.splitlines()
    if damage in ("middle", "tail"):
        assert "skipped 1 corrupt chunk(s) (CRC or decompression failed)" in out
    else:
        assert f"kept everything up to byte {start}, discarded {end - start} trailing bytes" in out
    assert BagReader(bag).message_count == 400


def test_repair_of_a_good_bag_changes_nothing_and_restores_a_lost_metadata_file(tmp_path):
    bag = tmp_path / "good"
    _write_bag(bag, count=50, flush_every=10)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    report = repair_bag(bag)
    assert report.message_count == 50 and not report.metadata_written
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    (bag / "metadata.yaml").unlink()
    assert repair_bag(bag).metadata_written
    assert yaml.safe_load((bag / "metadata.yaml").read_bytes()) == yaml.safe_load(before["metadata.yaml"])


def test_sigkilled_recorder_is_recovered_by_rcm_bag_repair(tmp_path):
    """The recorder (console script, own process) is SIGKILLed while JointState flows at 200 Hz,
    just before a flush is due: the most it can lose."""
    bag = tmp_path / "bag"
    flush_period = 0.5
    with ros_context() as (context, domain):
        node = Node("repair_test", context=context)
        publisher = node.create_publisher(
            JointState, "/kill/joints", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        )
        spinner = Spinner(node, context)
        command = node_command(
            "recorder",
            "-p",
            f"output:={bag}",
            "-p",
            "topics:=[/kill/joints]",
            "-p",
            f"flush_period:={flush_period}",
            "-p",
            f"chunk_size:={64 << 20}",
            "-p",
            "compression:=lz4",
        )
        segments = shm_segments()
        with processes([command], ros_env(domain), tmp_path) as (recorder,):
            wait_for(lambda: publisher.get_subscription_count() >= 1, 30.0, spin=spinner.spin, what="the recorder")
            spinner.spin(0.3)
            sent_at: list[float] = []
            mcap = next(bag.glob("*.mcap"))
            size, flushed_at = mcap.stat().st_size, []  # its 64 MiB chunks never fill: it grows at flushes only
            start = time.monotonic()
            for i in range(1000):  # at most 5 s at 200 Hz
                time.sleep(max(0.0, start + i / 200.0 - time.monotonic()))
                msg = JointState(name=["a"], position=[float(i)])
                publisher.publish(msg)
                sent_at.append(time.monotonic())
                if mcap.stat().st_size > size:
                    size = mcap.stat().st_size
                    flushed_at.append(sent_at[-1])
                # From 2 s on, the kill comes 30 ms before the next flush is due (one period after the last).
                if i >= 400 and flushed_at and sent_at[-1] >= flushed_at[-1] + flush_period - 0.03:
                    break
            killed_at = time.monotonic()
            recorder.kill()
            recorder.wait(timeout=10)
        remove_stale_segments(segments)  # the killed recorder's Fast DDS shared memory
        node.destroy_node()
    assert not (bag / "metadata.yaml").exists()
    assert scan_mcap(next(bag.glob("*.mcap"))).problem  # no footer: the writer never finished

    result = subprocess.run([REPAIR, str(bag)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "/kill/joints" in result.stdout and "recovered" in result.stdout

    counts, types, messages = read_bag(bag)
    positions = [float(m.position[0]) for _, m, _ in messages["/kill/joints"]]
    assert types["/kill/joints"] == JS
    assert positions == list(range(len(positions)))  # complete prefix, every message decodes
    assert counts["/kill/joints"] == len(positions)
    # Lost: what was sent after the last flush, nearly one flush period as the kill comes 30 ms
    # before the next flush is due. Measured (5 runs): 96 messages, sent within 0.474-0.475 s before
    # the kill. The recorder's _flush and _take, timed in its process (5 runs): flushes at most 1 ms
    # late and done in < 1 ms; takes up to 35 ms apart when it gets no core. The margin, 0.1 s on
    # 0.5 s, leaves 0.125 s above the measured loss for such a stall of this loop (a later kill) or
    # of the recorder's flush (seen later): up to 70 ms of flush lateness in the loaded graph runs
    # of test_recorder_loss.py.
    margin = 0.1
    lost = len(sent_at) - len(positions)
    window = killed_at - sent_at[len(positions)] if lost else 0.0
    printed = re.search(r"^  /kill/joints \[.*\]: (\d+), lost: (\d+)$", result.stdout, re.M)
    assert printed is not None, result.stdout
    print(f"\nlost {lost} of {len(sent_at)} (rcm-bag-repair: {printed.group(2)}), sent {window:.3f} s before the kill")
    assert window <= flush_period + margin
    assert lost <= 200 * (flush_period + margin)  # what one flush period (+ margin) at 200 Hz holds
    assert len(flushed_at) >= 3  # it flushed while the stream flowed
    assert int(printed.group(1)) == len(positions)
    # The recorder's own count (recorder_counts.json, written after every take): at most what was
    # lost, short of it by what came in after its last take (take_period 10 ms + a stall, as above).
    assert lost - 200 * margin <= int(printed.group(2)) <= lost


def test_repair_reports_a_missing_bag(tmp_path):
    result = subprocess.run([REPAIR, str(tmp_path / "nope")], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "does not exist" in result.stderr
