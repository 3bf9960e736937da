"""rcm_surgery.ros.cdr against rclpy's own serialization and over real DDS.

The layout (and so the padding positions) is recomputed here from the .msg definitions,
independently of the module, because rclpy leaves padding and trailing bytes uninitialised.
"""

from __future__ import annotations

import array
import contextlib
import hashlib
import os
import struct
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, PoseStamped, TwistStamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState

from rcm_surgery.ros import cdr

NS = 1_000_000_000
STAMPS = [
    0,
    1,
    NS - 1,
    NS,
    2 * NS - 1,
    1_700_000_000 * NS + 999_999_999,
    (2**31 - 1) * NS + NS - 1,
    -1,
    -(2**31) * NS,
    -5 * NS + 7,
]
NAME_POOL = ["", "a", "ab", "abc", "abcd", "abcde", "lwr_joint_1", "épaule", "关节7", "🤖arm", "x" * 17]
SPECIAL = [
    0.0,
    -0.0,
    np.nan,
    -np.nan,
    np.inf,
    -np.inf,
    5e-324,
    -5e-324,
    2.2250738585072014e-308,
    1.7976931348623157e308,
]
SPECIAL += [-1.7976931348623157e308, 1e-300, -1e300, 1.0, -1.0, 123456789.123456789]
ASCII = np.array(list("abcdefghijklmnopqrstuvwxyz_/0123456789"))


def frame_ids() -> list[str]:
    """Byte lengths 0..20 (every alignment case) plus non-ASCII ones."""
    rng = np.random.default_rng(7)
    return ["".join(rng.choice(ASCII, size=n)) for n in range(21)] + ["wörld", "カメラ_frame", "tool_tip", "lwr_link_4"]


FRAMES = frame_ids()


def floats(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random doubles over many magnitudes and signs, about a third of them special values."""
    x = rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, size=n).astype(float)
    special = rng.random(n) < 0.35
    x[special] = rng.choice(np.array(SPECIAL), size=int(special.sum()))
    return x


def ros_time(ns: int) -> Time:
    sec, nsec = divmod(ns, NS)
    return Time(sec=sec, nanosec=nsec)


def time_ns(stamp: Time) -> int:
    return stamp.sec * NS + stamp.nanosec


def assert_same(actual: dict, expected: dict) -> None:
    """Field-wise equality; floats bit for bit (NaN payload and sign, -0.0 included)."""
    assert actual.keys() == expected.keys()
    for key, want in expected.items():
        got = actual[key]
        if isinstance(want, np.ndarray):
            got = np.asarray(got)
            assert got.dtype == np.float64, key
            assert got.shape == want.shape, key
            assert got.tobytes() == want.astype(np.float64).tobytes(), (key, got, want)
        else:
            assert type(got) is type(want), (key, got, want)
            assert got == want, (key, got, want)


# ---------------------------------------------------------------------------------------------- layout


class Layout:
    """Walks the plain-CDR layout of a message: where padding is and how long it is."""

    def __init__(self, align_empty: bool = False) -> None:
        self.offset = 4  # after the encapsulation header; alignment is relative to here
        self.padding: list[int] = []
        self.align_empty = align_empty  # as rmw_fastrtps' size estimate does, not its serializer

    def align(self, size: int) -> None:
        while (self.offset - 4) % size:
            self.padding.append(self.offset)
            self.offset += 1

    def primitive(self, size: int, count: int = 1) -> None:
        self.align(size)
        self.offset += size * count

    def string(self, text: str) -> None:
        self.primitive(4)
        self.offset += len(text.encode()) + 1

    def sequence(self, size: int, count: int) -> None:
        self.primitive(4)
        if count or self.align_empty:  # Fast-CDR does not align an empty sequence
            self.primitive(size, count)

    def header(self, frame_id: str) -> None:
        self.primitive(4)  # int32 sec
        self.primitive(4)  # uint32 nanosec
        self.string(frame_id)


def layout_of(kind: str, v: dict, align_empty: bool = False) -> Layout:
    lay = Layout(align_empty)
    if kind == "clock":
        lay.primitive(4, 2)
        return lay
    lay.header(v["frame"])
    if kind == "joint_state":
        lay.primitive(4)
        for name in v["names"]:
            lay.string(name)
        for key in ("position", "velocity", "effort"):
            lay.sequence(8, len(v[key]))
    elif kind == "image":
        lay.primitive(4, 2)
        lay.string(v["encoding"])
        lay.primitive(1)
        lay.primitive(4)
        lay.sequence(1, len(v["data"]))
    else:
        lay.primitive(8, {"pose": 7, "twist": 6, "wrench": 6, "point": 3}[kind])
    return lay


# ---------------------------------------------------------------------------------------------- types


@dataclass(frozen=True)
class Spec:
    """How to make, encode, decode and convert one message type; values are plain dicts."""

    msg_type: type
    cases: Callable[[np.random.Generator], list[dict]]
    encode: Callable[[dict], bytes]
    decode: Callable[[bytes], dict]
    to_msg: Callable[[dict], Any]
    from_msg: Callable[[Any], dict]


def header_values(view: Any) -> dict:
    return {"stamp": view.stamp_ns, "frame": view.frame_id}


def set_header(msg: Any, v: dict) -> Any:
    msg.header.stamp = ros_time(v["stamp"])
    msg.header.frame_id = v["frame"]
    return msg


def msg_header(msg: Any) -> dict:
    return {"stamp": time_ns(msg.header.stamp), "frame": msg.header.frame_id}


def joint_state_cases(rng: np.random.Generator) -> list[dict]:
    cases = []
    for i in range(150):
        names = tuple(rng.choice(np.array(NAME_POOL, dtype=object), size=int(rng.integers(0, 9))))
        sizes = [0, len(names), int(rng.integers(0, 12))]
        value = {"stamp": STAMPS[i % len(STAMPS)], "frame": FRAMES[i % len(FRAMES)], "names": tuple(map(str, names))}
        for key in ("position", "velocity", "effort"):
            value[key] = floats(rng, sizes[int(rng.integers(0, 3))])
        cases.append(value)
    return cases


def joint_state_to_msg(v: dict) -> JointState:
    msg = set_header(JointState(), v)
    msg.name = list(v["names"])
    msg.position = array.array("d", v["position"].tolist())
    msg.velocity = array.array("d", v["velocity"].tolist())
    msg.effort = array.array("d", v["effort"].tolist())
    return msg


def joint_state_from_msg(msg: JointState) -> dict:
    value = msg_header(msg) | {"names": tuple(msg.name)}
    return value | {key: np.array(getattr(msg, key), dtype=np.float64) for key in ("position", "velocity", "effort")}


def joint_state_values(view: cdr.JointStateView) -> dict:
    value = header_values(view) | {"names": view.names}
    return value | {"position": view.position, "velocity": view.velocity, "effort": view.effort}


def vector_cases(sizes: tuple[int, ...]) -> Callable[[np.random.Generator], list[dict]]:
    def cases(rng: np.random.Generator) -> list[dict]:
        return [
            {"stamp": STAMPS[i % len(STAMPS)], "frame": FRAMES[i % len(FRAMES)]}
            | {f"v{k}": floats(rng, size) for k, size in enumerate(sizes)}
            for i in range(60)
        ]

    return cases


def pose_to_msg(v: dict) -> PoseStamped:
    msg = set_header(PoseStamped(), v)
    p, o = v["v0"].tolist(), v["v1"].tolist()
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = p
    msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z, msg.pose.orientation.w = o
    return msg


def pose_from_msg(msg: PoseStamped) -> dict:
    p, o = msg.pose.position, msg.pose.orientation
    return msg_header(msg) | {"v0": np.array([p.x, p.y, p.z]), "v1": np.array([o.x, o.y, o.z, o.w])}


def set_vector3(target: Any, values: np.ndarray) -> None:
    target.x, target.y, target.z = values.tolist()


def vector3(source: Any) -> np.ndarray:
    return np.array([source.x, source.y, source.z])


def twist_to_msg(v: dict) -> TwistStamped:
    msg = set_header(TwistStamped(), v)
    set_vector3(msg.twist.linear, v["v0"])
    set_vector3(msg.twist.angular, v["v1"])
    return msg


def wrench_to_msg(v: dict) -> WrenchStamped:
    msg = set_header(WrenchStamped(), v)
    set_vector3(msg.wrench.force, v["v0"])
    set_vector3(msg.wrench.torque, v["v1"])
    return msg


def point_to_msg(v: dict) -> PointStamped:
    msg = set_header(PointStamped(), v)
    set_vector3(msg.point, v["v0"])
    return msg


def image_cases(rng: np.random.Generator) -> list[dict]:
    encodings = [("rgb8", 3, 1), ("mono8", 1, 1), ("16UC1", 1, 2), ("", 1, 1), ("bgra8", 4, 1), ("32FC1", 1, 4)]
    cases = []
    for i in range(40):
        encoding, channels, depth = encodings[i % len(encodings)]
        height, width = int(rng.integers(0, 6)), int(rng.integers(0, 7))
        step = width * channels * depth + int(rng.integers(0, 3))  # rows may be padded
        cases.append(
            {
                "stamp": STAMPS[i % len(STAMPS)],
                "frame": FRAMES[i % len(FRAMES)],
                "height": height,
                "width": width,
                "encoding": encoding,
                "is_bigendian": i % 2,
                "step": step,
                "data": rng.integers(0, 256, size=height * step, dtype=np.uint8).tobytes(),
            }
        )
    return cases


def image_to_msg(v: dict) -> Image:
    msg = set_header(Image(), v)
    msg.height, msg.width, msg.encoding, msg.is_bigendian, msg.step = (
        v["height"],
        v["width"],
        v["encoding"],
        v["is_bigendian"],
        v["step"],
    )
    msg.data = v["data"]
    return msg


def image_from_msg(msg: Image) -> dict:
    fields = {"height": msg.height, "width": msg.width, "encoding": msg.encoding, "is_bigendian": msg.is_bigendian}
    return msg_header(msg) | fields | {"step": msg.step, "data": bytes(msg.data)}


def image_values(view: cdr.ImageView) -> dict:
    fields = {"height": view.height, "width": view.width, "encoding": view.encoding, "is_bigendian": view.is_bigendian}
    return header_values(view) | fields | {"step": view.step, "data": bytes(view.data)}


def encode_image(v: dict) -> bytes:
    return cdr.encode_image(
        v["stamp"], v["frame"], v["height"], v["width"], v["encoding"], v["step"], v["data"], v["is_bigendian"]
    )


SPECS = {
    "joint_state": Spec(
        JointState,
        joint_state_cases,
        lambda v: cdr.JointStateEncoder(v["names"], v["frame"]).encode(
            v["stamp"], v["position"], v["velocity"], v["effort"]
        ),
        lambda b: joint_state_values(cdr.decode_joint_state(b)),
        joint_state_to_msg,
        joint_state_from_msg,
    ),
    "pose": Spec(
        PoseStamped,
        vector_cases((3, 4)),
        lambda v: cdr.PoseStampedEncoder(v["frame"]).encode(v["stamp"], v["v0"], v["v1"]),
        lambda b: (lambda w: header_values(w) | {"v0": w.position, "v1": w.orientation})(cdr.decode_pose_stamped(b)),
        pose_to_msg,
        pose_from_msg,
    ),
    "twist": Spec(
        TwistStamped,
        vector_cases((3, 3)),
        lambda v: cdr.TwistStampedEncoder(v["frame"]).encode(v["stamp"], v["v0"], v["v1"]),
        lambda b: (lambda w: header_values(w) | {"v0": w.linear, "v1": w.angular})(cdr.decode_twist_stamped(b)),
        twist_to_msg,
        lambda m: msg_header(m) | {"v0": vector3(m.twist.linear), "v1": vector3(m.twist.angular)},
    ),
    "wrench": Spec(
        WrenchStamped,
        vector_cases((3, 3)),
        lambda v: cdr.WrenchStampedEncoder(v["frame"]).encode(v["stamp"], v["v0"], v["v1"]),
        lambda b: (lambda w: header_values(w) | {"v0": w.force, "v1": w.torque})(cdr.decode_wrench_stamped(b)),
        wrench_to_msg,
        lambda m: msg_header(m) | {"v0": vector3(m.wrench.force), "v1": vector3(m.wrench.torque)},
    ),
    "point": Spec(
        PointStamped,
        vector_cases((3,)),
        lambda v: cdr.PointStampedEncoder(v["frame"]).encode(v["stamp"], v["v0"]),
        lambda b: (lambda w: header_values(w) | {"v0": w.point})(cdr.decode_point_stamped(b)),
        point_to_msg,
        lambda m: msg_header(m) | {"v0": vector3(m.point)},
    ),
    "clock": Spec(
        Clock,
        lambda rng: [{"stamp": s} for s in STAMPS],
        lambda v: cdr.encode_clock(v["stamp"]),
        lambda b: {"stamp": cdr.decode_clock(b)},
        lambda v: Clock(clock=ros_time(v["stamp"])),
        lambda m: {"stamp": time_ns(m.clock)},
    ),
    "image": Spec(
        Image, image_cases, encode_image, lambda b: image_values(cdr.decode_image(b)), image_to_msg, image_from_msg
    ),
}
KINDS = list(SPECS)


def cases_of(kind: str) -> list[dict]:
    return SPECS[kind].cases(np.random.default_rng(KINDS.index(kind) + 1))


def assert_bytes_match(kind: str, value: dict, ours: bytes, theirs: bytes) -> None:
    """Equal at every non-padding position; our padding is zero.

    rclpy's buffer has the length of rmw_fastrtps' size estimate, which aligns empty sequences
    too: up to 4 uninitialised bytes more per empty float64[] (12 for a JointState)."""
    lay = layout_of(kind, value)
    assert len(ours) == lay.offset
    assert len(theirs) == layout_of(kind, value, align_empty=True).offset >= len(ours)
    mask = np.ones(len(ours), dtype=bool)
    mask[lay.padding] = False
    a = np.frombuffer(ours, np.uint8)
    b = np.frombuffer(theirs, np.uint8, len(ours))
    assert np.array_equal(a[mask], b[mask]), np.flatnonzero((a != b) & mask)
    assert not a[~mask].any()


# ---------------------------------------------------------------------------------------------- against rclpy


@pytest.mark.parametrize("kind", KINDS)
def test_rclpy_reads_our_encoding(kind: str) -> None:
    spec = SPECS[kind]
    for value in cases_of(kind):
        ours = spec.encode(value)
        assert type(ours) is bytes
        assert ours[:4] == b"\x00\x01\x00\x00"
        assert_same(spec.from_msg(deserialize_message(ours, spec.msg_type)), value)


@pytest.mark.parametrize("kind", KINDS)
def test_our_bytes_equal_rclpy_bytes(kind: str) -> None:
    spec = SPECS[kind]
    for value in cases_of(kind):
        assert_bytes_match(kind, value, spec.encode(value), serialize_message(spec.to_msg(value)))


@pytest.mark.parametrize("kind", KINDS)
def test_we_read_rclpy_encoding(kind: str) -> None:
    spec = SPECS[kind]
    for value in cases_of(kind):
        theirs = serialize_message(spec.to_msg(value))
        assert_same(spec.decode(theirs), value)
        assert cdr.stamp_ns(theirs) == value["stamp"]
        assert_same(spec.decode(theirs + bytes(range(1, 9))), value)  # trailing bytes are accepted
        if kind == "joint_state":
            assert_same(joint_state_values(cdr.JointStateDecoder(value["names"]).decode(theirs)), value)


@pytest.mark.parametrize("kind", KINDS)
def test_truncated_and_garbled_data_raise_cdr_error(kind: str) -> None:
    spec = SPECS[kind]
    rng = np.random.default_rng(99)
    for value in cases_of(kind)[:12]:
        good = spec.encode(value)
        for length in range(len(good)):
            with pytest.raises(cdr.CdrError):
                spec.decode(good[:length])
        for _ in range(60):  # random corruption: a value or a CdrError, never another exception
            bad = np.frombuffer(good, np.uint8).copy()
            positions = rng.integers(0, len(bad), size=int(rng.integers(1, 4)))
            bad[positions] = rng.integers(0, 256, size=len(positions))
            with contextlib.suppress(cdr.CdrError):
                spec.decode(bad.tobytes())


@pytest.mark.parametrize("ident", [0x0002, 0x0003, 0x0006, 0x0007, 0x0008, 0x0009, 0x000A, 0x000B, 0x0100, 0xFFFF])
def test_unknown_encapsulation_raises(ident: int) -> None:
    good = cdr.PoseStampedEncoder("map").encode(1, (1, 2, 3), (0, 0, 0, 1))
    bad = ident.to_bytes(2, "big") + good[2:]
    decoders = [cdr.stamp_ns, cdr.decode_pose_stamped, cdr.decode_joint_state, cdr.JointStateDecoder([]).decode]
    decoders += [cdr.decode_twist_stamped, cdr.decode_wrench_stamped, cdr.decode_point_stamped, cdr.decode_image]
    for decode in decoders:
        with pytest.raises(cdr.CdrError, match=f"0x{ident:04x}"):
            decode(bad)


def test_malformed_strings_raise() -> None:
    good = cdr.JointStateEncoder(["ab"], "xyz").encode(5, [1.0])
    no_nul = good[:19] + b"!" + good[20:]  # frame_id's NUL at offset 19
    with pytest.raises(cdr.CdrError, match="NUL"):
        cdr.decode_joint_state(no_nul)
    bad_utf8 = good[:16] + b"\xff" + good[17:]
    for decode in (cdr.decode_joint_state, cdr.JointStateDecoder(["ab"]).decode):
        with pytest.raises(cdr.CdrError):
            decode(bad_utf8)
    huge_count = good[:20] + struct.pack("<I", 2**32 - 1) + good[24:]
    with pytest.raises(cdr.CdrError, match="name count"):
        cdr.decode_joint_state(huge_count)


# ---------------------------------------------------------------------------------------------- encoders


def test_encoders_reject_bad_input() -> None:
    pose = cdr.PoseStampedEncoder("map")
    with pytest.raises(cdr.CdrError, match="position"):
        pose.encode(0, (1.0, 2.0), (0.0, 0.0, 0.0, 1.0, 0.0))
    with pytest.raises(cdr.CdrError, match="int32"):
        pose.encode(2**31 * NS, (1, 2, 3), (0, 0, 0, 1))
    with pytest.raises(cdr.CdrError, match="int nanoseconds"):
        pose.encode(1.5, (1, 2, 3), (0, 0, 0, 1))
    with pytest.raises(cdr.CdrError, match="NUL"):
        cdr.JointStateEncoder(["a\x00b"])
    with pytest.raises(cdr.CdrError, match="int32"):
        cdr.JointStateEncoder(["a"]).encode(-(2**31) * NS - 1, [1.0])
    with pytest.raises(cdr.CdrError):
        cdr.JointStateEncoder(["a"]).encode(0, ["not a number"])
    with pytest.raises(cdr.CdrError, match="height"):
        cdr.encode_image(0, "", 2, 2, "mono8", 2, b"abc")
    with pytest.raises(cdr.CdrError, match="int32"):
        cdr.encode_clock(2**31 * NS)


def test_encoders_accept_numpy_and_sequences() -> None:
    q = np.arange(7.0)
    enc = cdr.JointStateEncoder([f"j{i}" for i in range(7)], "base")
    by_array = enc.encode(np.int64(3 * NS + 4), q, q[::-1], q.astype(np.float32))
    assert by_array == enc.encode(3 * NS + 4, q.tolist(), tuple(q[::-1]), [float(x) for x in q])
    view = cdr.decode_joint_state(by_array)
    assert view.stamp_ns == 3 * NS + 4 and view.frame_id == "base"
    assert not view.position.flags.writeable
    np.testing.assert_array_equal(view.effort, q)


def test_wrench_frame_changes_per_message() -> None:
    enc = cdr.WrenchStampedEncoder("tool_tip")
    for frame in ["lwr_link_4", "tool_tip", "", "lwr_link_4"] + FRAMES:
        data = enc.encode(11, (1, 2, 3), (4, 5, 6), frame_id=frame)
        msg = deserialize_message(data, WrenchStamped)
        assert msg.header.frame_id == frame
        assert cdr.decode_wrench_stamped(data).frame_id == frame
    assert cdr.decode_wrench_stamped(enc.encode(11, (1, 2, 3), (4, 5, 6))).frame_id == "tool_tip"


# ---------------------------------------------------------------------------------------------- fast decoder


def joint_state_variants(rng: np.random.Generator, names: list[str], count: int) -> Iterator[bytes]:
    """Messages with the given names: ours, rclpy's, and ours with garbage in every padding byte."""
    for i in range(count):
        value = {"stamp": STAMPS[i % len(STAMPS)], "frame": FRAMES[i % len(FRAMES)], "names": tuple(names)}
        for key in ("position", "velocity", "effort"):
            size = rng.choice([0, len(names), int(rng.integers(0, 10))], p=[0.2, 0.6, 0.2])
            value[key] = floats(rng, int(size))
        ours = SPECS["joint_state"].encode(value)
        yield ours
        yield serialize_message(joint_state_to_msg(value))
        garbage = bytearray(ours)
        for position in layout_of("joint_state", value).padding:
            garbage[position] = 0xA5
        yield bytes(garbage)


@pytest.mark.parametrize("names", [[f"lwr_joint_{i}" for i in range(1, 8)], [], ["", "é", "abcd", "🤖", "x" * 9]])
def test_fast_decoder_equals_general_decoder(names: list[str], monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(5)
    decoder = cdr.JointStateDecoder(names)
    messages = list(joint_state_variants(rng, names, 90))

    def must_not_fall_back(data: bytes) -> cdr.JointStateView:
        raise AssertionError("fast path not taken")

    general = [joint_state_values(cdr.decode_joint_state(data)) for data in messages]
    monkeypatch.setattr(cdr, "decode_joint_state", must_not_fall_back)
    for data, expected in zip(messages, general, strict=True):
        view = decoder.decode(data)
        assert view.names is decoder.names
        assert_same(joint_state_values(view), expected)


def test_fast_decoder_rejects_other_names_truncation_and_encapsulation() -> None:
    names = [f"lwr_joint_{i}" for i in range(1, 8)]
    decoder = cdr.JointStateDecoder(names)
    others = [names[:6], [*names, "extra"], names[::-1], [*names[:6], "lwr_joint_8"], [], ["lwr_joint_1x", *names[1:]]]
    for other in others:
        data = cdr.JointStateEncoder(other, "base").encode(1, np.zeros(len(other)))
        with pytest.raises(cdr.CdrError, match="differ from the expected") as info:
            decoder.decode(data)
        assert str(names) in str(info.value) and str(other) in str(info.value)
    good = cdr.JointStateEncoder(names, "base").encode(1, np.ones(7), np.ones(7), np.ones(7))
    assert decoder.decode(good + b"\x00" * 8).stamp_ns == 1
    for length in range(len(good)):
        with pytest.raises(cdr.CdrError):
            decoder.decode(good[:length])
    for ident in (b"\x00\x07", b"\x00\x03", b"\x01\x00"):
        with pytest.raises(cdr.CdrError, match="encapsulation"):
            decoder.decode(ident + good[2:])


def big_endian_joint_state(stamp: int, frame: str, names: list[str], arrays: list[list[float]]) -> bytes:
    """A big-endian JointState written field by field with explicit alignment."""
    out = bytearray(b"\x00\x00\x00\x00")

    def align(size: int) -> None:
        out.extend(bytes(-(len(out) - 4) % size))

    def put(fmt: str, *values: Any) -> None:
        align(struct.calcsize(fmt[-1]))
        out.extend(struct.pack(">" + fmt, *values))

    def put_string(text: str) -> None:
        raw = text.encode()
        put("I", len(raw) + 1)
        out.extend(raw + b"\x00")

    sec, nsec = divmod(stamp, NS)
    put("i", sec)
    put("I", nsec)
    put_string(frame)
    put("I", len(names))
    for name in names:
        put_string(name)
    for values in arrays:
        put("I", len(values))
        if values:
            put(f"{len(values)}d", *values)
    return bytes(out)


@pytest.mark.parametrize("frame", ["", "b", "base", "base_link", "ab"])
def test_big_endian_joint_state(frame: str) -> None:
    names = ["j1", "joint_two", ""]
    arrays = [[1.5, -2.25, np.inf], [], [np.pi]]
    data = big_endian_joint_state(-3 * NS + 17, frame, names, arrays)
    for view in (cdr.decode_joint_state(data), cdr.JointStateDecoder(names).decode(data)):
        assert (view.stamp_ns, view.frame_id, view.names) == (-3 * NS + 17, frame, tuple(names))
        for got, want in zip((view.position, view.velocity, view.effort), arrays, strict=True):
            assert got.dtype == np.float64 and got.dtype.isnative and not got.flags.writeable
            np.testing.assert_array_equal(got, want)
    assert cdr.stamp_ns(data) == -3 * NS + 17
    with pytest.raises(cdr.CdrError, match="differ"):
        cdr.JointStateDecoder(names[:2]).decode(data)


def test_big_endian_pose() -> None:
    for frame in ("", "m", "map", "mapx", "world_frame"):
        raw = frame.encode() + b"\x00"
        head = struct.pack(">iII", 4, 5, len(raw)) + raw
        data = b"\x00\x00\x00\x00" + head + bytes(-len(head) % 8) + struct.pack(">7d", 1, 2, 3, 0.5, 0.5, 0.5, 0.5)
        view = cdr.decode_pose_stamped(data)
        assert (view.stamp_ns, view.frame_id) == (4 * NS + 5, frame)
        np.testing.assert_array_equal(view.position, [1, 2, 3])
        np.testing.assert_array_equal(view.orientation, [0.5] * 4)


# ---------------------------------------------------------------------------------------------- image


def test_large_image_round_trip_without_copy() -> None:
    rng = np.random.default_rng(3)
    pixels = rng.integers(0, 256, size=(720, 1280, 3), dtype=np.uint8)
    digest = hashlib.sha256(pixels.tobytes()).hexdigest()
    data = cdr.encode_image(7 * NS + 9, "camera_optical", 720, 1280, "rgb8", 1280 * 3, pixels)
    msg = deserialize_message(data, Image)
    assert (msg.height, msg.width, msg.encoding, msg.step, msg.is_bigendian) == (720, 1280, "rgb8", 3840, 0)
    assert time_ns(msg.header.stamp) == 7 * NS + 9 and msg.header.frame_id == "camera_optical"
    received = np.frombuffer(msg.data, np.uint8).reshape(720, 1280, 3)
    for row, col in [(0, 0), (719, 1279), (360, 640), (17, 1000)]:
        np.testing.assert_array_equal(received[row, col], pixels[row, col])
    assert hashlib.sha256(msg.data).hexdigest() == digest

    theirs = serialize_message(msg)
    value = image_from_msg(msg)
    assert_bytes_match("image", value, data, theirs)
    for buffer in (data, theirs, bytearray(theirs), memoryview(theirs)):
        view = cdr.decode_image(buffer)
        assert np.shares_memory(view.data, np.frombuffer(buffer, np.uint8)), type(buffer)
        assert (view.height, view.width, view.encoding, view.step) == (720, 1280, "rgb8", 3840)
        assert hashlib.sha256(view.data).hexdigest() == digest
        np.testing.assert_array_equal(view.data.reshape(720, 1280, 3)[719, 1279], pixels[719, 1279])
    assert not cdr.decode_image(data).data.flags.writeable


# ---------------------------------------------------------------------------------------------- over DDS


@pytest.fixture(scope="module")
def ros() -> Iterator[tuple[Any, Any]]:
    """A node on its own context and domain (150..199), discovery on localhost only."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_STATIC_PEERS", None)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=150 + os.getpid() % 50)
    node = executor = None
    try:
        node = rclpy.create_node("test_cdr", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        yield node, executor
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.shutdown(context=context)


def spin_until(executor: Any, condition: Callable[[], bool], what: str, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        executor.spin_once(timeout_sec=0.01)


def transfer(ros: tuple[Any, Any], msg_type: type, topic: str, message: Any, raw: bool) -> Any:
    """Publish ``message`` (a message or bytes) once and return what a (raw) subscription receives."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    node, executor = ros
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    received: list = []
    subscription = node.create_subscription(msg_type, topic, received.append, qos, raw=raw)
    publisher = node.create_publisher(msg_type, topic, qos)
    try:
        spin_until(executor, lambda: publisher.get_subscription_count() > 0, f"a subscription on {topic}")
        publisher.publish(message)
        spin_until(executor, lambda: bool(received), f"a message on {topic}")
    finally:
        node.destroy_publisher(publisher)
        node.destroy_subscription(subscription)
    return received[0]


@pytest.mark.parametrize("kind", KINDS)
def test_over_dds(ros: tuple[Any, Any], kind: str) -> None:
    spec = SPECS[kind]
    for index, value in enumerate(cases_of(kind)[:3]):
        topic = f"/test_cdr/{kind}_{index}"
        data = transfer(ros, spec.msg_type, topic + "_raw", spec.to_msg(value), raw=True)
        assert type(data) is bytes
        assert_same(spec.decode(data), value)
        message = transfer(ros, spec.msg_type, topic + "_msg", spec.encode(value), raw=False)
        assert isinstance(message, spec.msg_type)
        assert_same(spec.from_msg(message), value)
