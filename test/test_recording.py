"""Recorder: a bag written while real publishers run is read back by the independent rosbags library."""

from __future__ import annotations

import re
import signal
import struct
import subprocess
import time

import pytest
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.typesys import get_types_from_msg
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState

from rcm_surgery.recording import BagError, BagWriter
from rcm_surgery.recording.clock import ReceiveClock
from rcm_surgery.recording.msgdefs import DELIMITER, message_definition, msg_dependencies
from rcm_surgery.recording.throttle import RateGate
from rcm_surgery.recording.topics import select_topics
from rcm_surgery.ros.cdr import decode_clock
from recording_support import Spinner, read_bag, ros_context
from ros_helpers import ROOT, node_command, processes, ros_env, wait_for

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


# -- ROS-free parts ---------------------------------------------------------------------------
def test_receive_clock_gives_the_last_clock_received_before_a_message():
    clock = ReceiveClock(keep=3)
    assert clock.at(5) is None and not clock
    for received, sim in ((100, 2_000_000), (300, 4_000_000), (200, 3_000_000)):  # taken out of order
        clock.add(received, sim)
    assert [clock.at(t) for t in (50, 100, 199, 250, 10**12)] == [2_000_000, 2_000_000, 2_000_000, 3_000_000, 4_000_000]
    clock.add(400, 5_000_000)  # keep=3: the oldest entry goes
    assert clock.at(150) == 3_000_000 and clock.latest == 5_000_000


def test_decode_clock_reads_what_rclpy_serializes():
    from rclpy.serialization import serialize_message

    message = Clock()
    message.clock.sec, message.clock.nanosec = 12, 345
    assert decode_clock(serialize_message(message)) == 12_000_000_345
    assert decode_clock(b"\x00\x00\x00\x00" + struct.pack(">iI", 1, 2)) == 1_000_000_002  # big-endian CDR
    with pytest.raises(ValueError, match="12 bytes"):
        decode_clock(b"\x00\x01\x00\x00")


def test_message_definition_has_rosbag2_layout_and_parses_with_rosbags():
    text = message_definition("nav_msgs/msg/Path")
    sections = text.split("\n" + DELIMITER)
    assert sections[0].rstrip().endswith("geometry_msgs/PoseStamped[] poses")
    names = [s.splitlines()[0] for s in sections[1:]]
    # depth first, each level sorted, every type once (rosbag2's LocalMessageDefinitionSource)
    assert names == [
        "MSG: geometry_msgs/PoseStamped",
        "MSG: geometry_msgs/Pose",
        "MSG: geometry_msgs/Point",
        "MSG: geometry_msgs/Quaternion",
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    types = get_types_from_msg(text, "nav_msgs/msg/Path")
    assert {"nav_msgs/msg/Path", "geometry_msgs/msg/Quaternion", "builtin_interfaces/msg/Time"} <= set(types)


def test_dependencies_of_arrays_constants_and_bounded_fields():
    text = "# Header h\nuint8 FOO=1\nstring<=5 s\nPoint[<=3] a\nstd_msgs/Header[] hs  # c\nfloat64[9] m\n"
    assert msg_dependencies(text, "geometry_msgs") == ["geometry_msgs/Point", "std_msgs/Header"]


def test_rate_gate_keeps_every_third_frame_of_a_jittery_30hz_stream():
    gate = RateGate(10.0)
    times = [round(i * 1e9 / 30 + (1e6 if i % 2 else -1e6)) for i in range(300)]
    kept = [t for t in times if gate.accept(t)]
    assert len(kept) == pytest.approx(100, abs=2)
    assert all(gate.accept(t) for t in times[:5]) is False  # time going back restarts the gate: first passes
    assert RateGate(0.0).accept(0) and RateGate(0.0).accept(0)


def test_topic_selection():
    available = {"/a": "x/msg/A", "/b": "x/msg/B", "/_hidden": "x/msg/C", "/s/_action/status": "x/msg/D"}
    assert set(select_topics(available)) == {"/a", "/b"}
    assert set(select_topics(available, exclude=["/b"])) == {"/a"}
    assert set(select_topics(available, include=["/b", "/_hidden"])) == {"/b", "/_hidden"}
    assert set(select_topics(available, include_hidden=True)) == set(available)


def test_writer_never_overwrites(tmp_path):
    existing = tmp_path / "bag"
    existing.mkdir()
    (existing / "keep.txt").write_text("mine")
    with pytest.raises(BagError, match="already exists"):
        BagWriter(existing)
    assert [p.name for p in existing.iterdir()] == ["keep.txt"]


# -- the recorder node over DDS ---------------------------------------------------------------
def _js(i: int) -> JointState:
    msg = JointState(name=[f"a{k}" for k in range(1, 8)], position=[i + 0.1 * k for k in range(7)])
    msg.velocity, msg.effort = [float(i)] * 7, [-float(i)] * 7
    msg.header.stamp, msg.header.frame_id = Time(sec=i // 1000, nanosec=(i % 1000) * 1000), "base"
    return msg


def _image(i: int) -> Image:
    msg = Image(height=6, width=8, encoding="rgb8", step=24, data=bytes([(i + k) % 256 for k in range(144)]))
    msg.header.stamp = Time(sec=i)
    return msg


def _diagnostics(i: int) -> DiagnosticArray:
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name=f"check{i}", message="ok", hardware_id="hw")
    status.values = [KeyValue(key="i", value=str(i))]
    return DiagnosticArray(status=[status])


def _path() -> PathMsg:
    msg = PathMsg()
    msg.header.frame_id = "lwr_base_link"
    for k in range(3):
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.orientation.w = 0.1 * k, 1.0
        msg.poses.append(pose)
    return msg


SIM_START = 100 * 10**9  # sim time of the test's /clock at the start


def test_recorder_writes_what_was_published(tmp_path):
    """JointState at 300 Hz, poses, a latched path published before the recorder, throttled images, diagnostics."""
    bag = tmp_path / "run" / "bag"
    with ros_context() as (context, domain):
        node = rclpy_node(context)
        pubs = {
            "/t/joints": node.create_publisher(JointState, "/t/joints", RELIABLE),
            "/t/pose": node.create_publisher(PoseStamped, "/t/pose", RELIABLE),
            "/t/image": node.create_publisher(Image, "/t/image", RELIABLE),
            "/t/diag": node.create_publisher(DiagnosticArray, "/t/diag", RELIABLE),
            "/t/path": node.create_publisher(PathMsg, "/t/path", LATCHED),
        }
        clock = node.create_publisher(Clock, "/clock", 10)
        pubs["/t/path"].publish(_path())  # before the recorder exists: transient local delivers it
        spinner = Spinner(node, context)
        wall0 = time.monotonic()

        def tick_clock() -> None:
            clock.publish(Clock(clock=_stamp(SIM_START + round((time.monotonic() - wall0) * 1e9))))

        command = node_command(
            "recorder",
            "-p",
            f"output:={bag}",
            "-p",
            "image_rate_hz:=10.0",
            "-p",
            "use_sim_time:=true",
            "-p",
            "flush_period:=0.3",
            "-p",
            "exclude_topics:=[/parameter_events]",
        )
        with processes([command], ros_env(domain), tmp_path) as (recorder,):

            def ready() -> bool:
                tick_clock()
                return all(p.get_subscription_count() >= 1 for p in pubs.values())

            wait_for(ready, 30.0, spin=lambda: spinner.spin(0.02), what="the recorder's subscriptions")
            sent: dict[str, list] = {name: [] for name in pubs}
            sent["/t/path"].append(_path())
            image_times: list[float] = []
            start = time.monotonic()
            for i in range(750):  # 2.5 s at 300 Hz
                time.sleep(max(0.0, start + i / 300.0 - time.monotonic()))
                if i % 3 == 0:
                    tick_clock()  # 100 Hz sim clock
                for name, every, make in (
                    ("/t/joints", 1, _js),
                    ("/t/pose", 6, _pose),
                    ("/t/image", 10, _image),
                    ("/t/diag", 60, _diagnostics),
                ):
                    if i % every == 0:
                        msg = make(i)
                        pubs[name].publish(msg)
                        sent[name].append(msg)
                        if name == "/t/image":
                            image_times.append(time.monotonic())
            spinner.spin(0.5)
            recorder.send_signal(signal.SIGINT)
            assert recorder.wait(timeout=20) == 0
        node.destroy_node()
    log = next(tmp_path.glob("proc0_*.log")).read_text()
    reported = {m[0]: int(m[1]) for m in re.findall(r"^\s+(/\S+) \[\S+\]: (\d+)$", log, re.MULTILINE)}

    counts, types, messages = read_bag(bag)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    listed = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert counts == reported == {name: t["message_count"] for name, t in listed.items()}
    assert info["message_count"] == sum(counts.values())
    assert {name: t["topic_metadata"]["type"] for name, t in listed.items()} == types
    assert types["/t/path"] == "nav_msgs/msg/Path" and types["/t/diag"] == "diagnostic_msgs/msg/DiagnosticArray"
    assert listed["/t/path"]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert listed["/t/joints"]["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert "/parameter_events" not in counts

    # every reliable stream complete, in order, with its values
    for name in ("/t/joints", "/t/pose", "/t/diag", "/t/path"):
        assert [_key(name, m) for _, m, _ in messages[name]] == [_key(name, m) for m in sent[name]], name
    assert messages["/t/diag"][1][1].status[0].values[0].value == "60"
    assert [p.pose.position.x for p in messages["/t/path"][0][1].poses] == pytest.approx([0.0, 0.1, 0.2])

    # images throttled to 10 Hz of the recording clock, each one a published frame
    images = messages["/t/image"]
    published = {m.header.stamp.sec: bytes(m.data) for m in sent["/t/image"]}
    expected = (image_times[-1] - image_times[0]) * 10.0 + 1  # 10 Hz over the span the frames were sent in
    assert 0.8 * expected <= len(images) <= 1.1 * expected + 1
    assert all(bytes(m.data) == published[m.header.stamp.sec] for _, m, _ in images)
    rate = (len(images) - 1) / ((images[-1][0] - images[0][0]) * 1e-9)
    assert rate == pytest.approx(10.0, rel=0.15)

    # log times are sim times (the latched path waited for the first /clock instead of getting 0)
    times = [t for topic in messages.values() for t, _, _ in topic]
    assert min(times) >= SIM_START and max(times) < SIM_START + 60 * 10**9
    assert info["starting_time"]["nanoseconds_since_epoch"] == min(times)
    assert info["duration"]["nanoseconds"] == max(times) - min(times)


def test_recorder_refuses_an_existing_output(tmp_path):
    """Started like a user does (script + parameter file): clear error, non-zero exit, nothing touched."""
    existing = tmp_path / "old_bag"
    existing.mkdir()
    (existing / "metadata.yaml").write_text("precious\n")
    with ros_context() as (_context, domain):
        result = subprocess.run(
            [str(ROOT / "scripts" / "recorder.sh"), "--ros-args", "-p", f"output:={existing}"],
            env=ros_env(domain),
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert result.returncode != 0
    assert "already exists" in result.stdout + result.stderr
    assert [p.name for p in existing.iterdir()] == ["metadata.yaml"]
    assert (existing / "metadata.yaml").read_text() == "precious\n"


# -- helpers ----------------------------------------------------------------------------------
def rclpy_node(context) -> Node:
    return Node("recording_test", context=context)


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def _pose(i: int) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp, msg.header.frame_id = Time(sec=i), "base"
    msg.pose.position.x, msg.pose.position.y, msg.pose.orientation.w = 0.001 * i, -0.5, 1.0
    return msg


def _key(topic: str, msg) -> tuple:
    """The published values of a message; the same attributes exist on rclpy and rosbags messages."""
    if topic == "/t/joints":
        stamp = msg.header.stamp
        fields = (msg.position, msg.velocity, msg.effort)
        return (stamp.sec, stamp.nanosec, msg.header.frame_id, list(msg.name), *(tuple(map(float, f)) for f in fields))
    if topic == "/t/pose":
        p = msg.pose
        return msg.header.stamp.sec, msg.header.frame_id, p.position.x, p.position.y, p.orientation.w
    if topic == "/t/diag":
        s = msg.status[0]
        level = s.level if isinstance(s.level, int) else s.level[0]  # rclpy: bytes, rosbags: int
        return level, s.name, s.message, s.hardware_id, [(v.key, v.value) for v in s.values]
    return msg.header.frame_id, [(q.pose.position.x, q.pose.orientation.w) for q in msg.poses]


def test_recorder_composed_with_a_publisher_in_one_executor(tmp_path):
    """Usable as a class next to other nodes in one executor; publish times are the DDS source times."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from rcm_surgery.nodes.recorder import RecorderNode

    bag = tmp_path / "composed"
    with ros_context() as (context, _domain):
        overrides = [Parameter("output", value=str(bag)), Parameter("topics", value=["/c/joints"])]
        recorder = RecorderNode(context=context, parameter_overrides=overrides)
        node = Node("composed_publisher", context=context)
        publisher = node.create_publisher(JointState, "/c/joints", RELIABLE)
        executor = SingleThreadedExecutor(context=context)
        for each in (recorder, node):
            executor.add_node(each)
        wait_for(lambda: publisher.get_subscription_count() >= 1, 20.0, spin=lambda: executor.spin_once(0.02))
        for i in range(20):
            publisher.publish(_js(i))
            executor.spin_once(timeout_sec=0.01)
        wait_for(lambda: recorder.message_counts()["/c/joints"] == 20, 10.0, spin=lambda: executor.spin_once(0.02))
        recorder.close()
        executor.shutdown()
        for each in (recorder, node):
            each.destroy_node()
    counts, _, messages = read_bag(bag)
    assert counts == {"/c/joints": 20}
    assert [_key("/t/joints", m) for _, m, _ in messages["/c/joints"]] == [_key("/t/joints", _js(i)) for i in range(20)]
    with open(next(bag.glob("*.mcap")), "rb") as handle:
        records = [m for _, _, m in make_reader(handle).iter_messages()]
    assert all(0 < m.publish_time <= m.log_time for m in records)  # source time: published before received
    assert [m.sequence for m in records] == list(range(1, 21))  # the publisher's sequence numbers
