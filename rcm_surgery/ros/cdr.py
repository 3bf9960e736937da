"""Fixed-layout CDR codec for the per-cycle messages, so nodes can publish and take raw bytes.

rclpy's message objects cost tens of microseconds per message (conversion to and from C);
publishing ``bytes`` and subscribing with ``raw=True`` skips them. The bytes here are exactly
what rmw_fastrtps puts on the wire: plain CDR (XCDR1), a 4-byte encapsulation header
(``00 01 00 00`` little endian, ``00 00 00 00`` big endian), then the payload with every
primitive aligned to its size relative to the payload start (buffer offset 4); strings are a
uint32 length counting the NUL, the UTF-8 bytes and the NUL; sequences are a uint32 count and
the elements, and an empty sequence is not aligned (as Fast-CDR does). Padding is written as
zeros; the decoders ignore it (other writers leave it uninitialised) and accept trailing bytes.

Pure Python + struct + numpy, no rclpy, so that it works and is tested anywhere.
Stamps are int nanoseconds, ``sec * 10**9 + nanosec``.

Decoded float arrays are read-only numpy views into the (immutable) message ``bytes`` for
little-endian messages (at addresses 4 mod 8, so numpy flags them unaligned: fine for reading);
big-endian messages give read-only native copies. Other bytes-like input is copied to ``bytes``
first, except by decode_image.

7-joint JointState here: encode 1.2 us, decode 2.1 us vs rclpy serialize_message 5.5 us, deserialize_message 12 us.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "CdrError",
    "ImageView",
    "JointStateDecoder",
    "JointStateEncoder",
    "JointStateView",
    "PointStampedEncoder",
    "PointView",
    "PoseStampedEncoder",
    "PoseView",
    "TwistStampedEncoder",
    "TwistView",
    "UnsupportedEncodingError",
    "WrenchStampedEncoder",
    "WrenchView",
    "decode_clock",
    "decode_image",
    "decode_joint_state",
    "decode_point_stamped",
    "decode_pose_stamped",
    "decode_twist_stamped",
    "decode_wrench_stamped",
    "encode_clock",
    "encode_image",
    "stamp_ns",
]


class CdrError(ValueError):
    """Bytes that are not a plain-CDR message of the expected type (or values that cannot be encoded)."""


class UnsupportedEncodingError(CdrError):
    """A valid header of an encapsulation this codec does not read (XCDR2, parameter lists): the
    caller falls back to rclpy's deserialization (ros.messages.RawInput)."""


_NS = 1_000_000_000
_ENCAP_LE = b"\x00\x01\x00\x00"
_ENDIAN = {b"\x00\x01": "<", b"\x00\x00": ">"}
_ENCAP_NAMES = {
    0x0002: "PL_CDR_BE",
    0x0003: "PL_CDR_LE",
    0x0006: "XCDR2 CDR2_BE",
    0x0007: "XCDR2 CDR2_LE",
    0x0008: "XCDR2 D_CDR2_BE",
    0x0009: "XCDR2 D_CDR2_LE",
    0x000A: "XCDR2 PL_CDR2_BE",
    0x000B: "XCDR2 PL_CDR2_LE",
}
_U32 = {e: struct.Struct(e + "I") for e in "<>"}
_STAMP = {e: struct.Struct(e + "iI") for e in "<>"}
_STAMP_LEN = {e: struct.Struct(e + "iII") for e in "<>"}  # sec, nanosec, frame_id length
_IMAGE_DIMS = {e: struct.Struct(e + "II") for e in "<>"}
_F8 = {"<": np.dtype("<f8"), ">": np.dtype(">f8")}
_LE_STAMP_LEN = _STAMP_LEN["<"]
_LE_U32 = _U32["<"]
_LE_F8 = _F8["<"]
_CLOCK = struct.Struct("<4siI")
_EMPTY = np.empty(0)
_EMPTY.flags.writeable = False
# What a malformed buffer can raise inside the decoders; all are turned into CdrError.
_ERRORS = (struct.error, ValueError, IndexError, UnicodeDecodeError, KeyError)
_STRUCT_CACHE_SIZE = 64  # packers kept per encoder (array-length combinations or frame ids)


# ---------------------------------------------------------------------------------------------- views


@dataclass(slots=True, frozen=True, eq=False)
class JointStateView:
    """sensor_msgs/JointState; eq=False because numpy fields make field-wise == ambiguous."""

    stamp_ns: int
    frame_id: str
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass(slots=True, frozen=True, eq=False)
class PoseView:
    """geometry_msgs/PoseStamped: position (3,), orientation (4,) as x, y, z, w."""

    stamp_ns: int
    frame_id: str
    position: np.ndarray
    orientation: np.ndarray


@dataclass(slots=True, frozen=True, eq=False)
class TwistView:
    """geometry_msgs/TwistStamped: linear (3,), angular (3,)."""

    stamp_ns: int
    frame_id: str
    linear: np.ndarray
    angular: np.ndarray


@dataclass(slots=True, frozen=True, eq=False)
class WrenchView:
    """geometry_msgs/WrenchStamped: force (3,), torque (3,)."""

    stamp_ns: int
    frame_id: str
    force: np.ndarray
    torque: np.ndarray


@dataclass(slots=True, frozen=True, eq=False)
class PointView:
    """geometry_msgs/PointStamped: point (3,)."""

    stamp_ns: int
    frame_id: str
    point: np.ndarray


@dataclass(slots=True, frozen=True, eq=False)
class ImageView:
    """sensor_msgs/Image; ``data`` is a uint8 view of the message buffer (no copy; read-only for bytes)."""

    stamp_ns: int
    frame_id: str
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: np.ndarray


# ---------------------------------------------------------------------------------------------- decoding


def _encapsulation_error(data: bytes) -> CdrError:
    if len(data) < 4:
        return CdrError(f"{len(data)} bytes are too short for a CDR encapsulation header")
    ident = int.from_bytes(data[:2], "big")
    name = _ENCAP_NAMES.get(ident)
    if name is None:
        return CdrError(f"unknown CDR encapsulation 0x{ident:04x}")
    return UnsupportedEncodingError(
        f"unsupported CDR encapsulation 0x{ident:04x} ({name}); only plain CDR 0x0000/0x0001 is handled"
    )


def _endian(data: bytes) -> str:
    e = _ENDIAN.get(data[:2])
    if e is None or len(data) < 4:
        raise _encapsulation_error(data)
    return e


def _string(data: bytes, off: int, u32: struct.Struct, what: str) -> tuple[str, int]:
    """The string whose length field is at ``off`` (already aligned) and the offset after it."""
    (n,) = u32.unpack_from(data, off)
    start = off + 4
    end = start + n
    if end > len(data):
        raise CdrError(f"{what}: string of {n} bytes at offset {off} runs past the end ({len(data)} bytes)")
    if n == 0:  # not written by Fast-CDR, but legal for other writers
        return "", end
    if data[end - 1] != 0:
        raise CdrError(f"{what}: string at offset {off} is not NUL-terminated")
    return str(data[start : end - 1], "utf-8"), end


def _header(data: bytes, e: str) -> tuple[int, str, int]:
    """(stamp_ns, frame_id, offset after frame_id) of a std_msgs/Header at the payload start."""
    sec, nsec, n = _STAMP_LEN[e].unpack_from(data, 4)
    end = 16 + n
    if end > len(data):
        raise CdrError(f"frame_id of {n} bytes runs past the end ({len(data)} bytes)")
    if n == 0:
        return sec * _NS + nsec, "", end
    if data[end - 1] != 0:
        raise CdrError("frame_id is not NUL-terminated")
    return sec * _NS + nsec, str(data[16 : end - 1], "utf-8"), end


def _doubles(data: bytes, e: str, off: int, count: int) -> np.ndarray:
    """``count`` float64 at ``off`` (already aligned): a read-only view, or a native copy if big endian."""
    if off + 8 * count > len(data):
        raise CdrError(f"{count} float64 at offset {off} run past the end ({len(data)} bytes)")
    values = np.frombuffer(data, _F8[e], count, off)
    if e == ">":
        values = values.astype(np.float64)
        values.flags.writeable = False
    return values


def _double_sequence(data: bytes, e: str, off: int) -> tuple[np.ndarray, int]:
    """A float64[] whose count is at ``off`` (4-aligned) and the offset after it."""
    (count,) = _U32[e].unpack_from(data, off)
    off += 4
    if count == 0:
        return _EMPTY, off
    off += (4 - off) & 7  # align 8 relative to the payload start (buffer offset 4)
    return _doubles(data, e, off, count), off + 8 * count


def _bytes(data: bytes | bytearray | memoryview) -> bytes:
    return data if type(data) is bytes else bytes(data)


def _fail(kind: str, exc: Exception) -> CdrError:
    if isinstance(exc, CdrError):
        return type(exc)(f"{kind}: {exc}")  # an UnsupportedEncodingError stays one
    return CdrError(f"{kind}: malformed or truncated CDR data ({type(exc).__name__}: {exc})")


def stamp_ns(data: bytes) -> int:
    """The header stamp of any stamped message (bytes 4..12), or the time of a rosgraph_msgs/Clock."""
    if type(data) is not bytes:
        data = bytes(data[:12])  # not the whole of a large image
    try:
        sec, nsec = _STAMP[_endian(data)].unpack_from(data, 4)
    except _ERRORS as exc:
        raise _fail("stamp", exc) from None
    return sec * _NS + nsec


def decode_clock(data: bytes) -> int:
    """rosgraph_msgs/Clock as int nanoseconds."""
    return stamp_ns(data)


def _decode_joint_state(data: bytes) -> JointStateView:
    e = _endian(data)
    stamp, frame, off = _header(data, e)
    u32 = _U32[e]
    off = (off + 3) & ~3
    (count,) = u32.unpack_from(data, off)
    off += 4
    if 4 * count > len(data) - off:
        raise CdrError(f"name count {count} does not fit in {len(data)} bytes")
    names = []
    for _ in range(count):
        name, off = _string(data, (off + 3) & ~3, u32, "name")
        names.append(name)
    position, off = _double_sequence(data, e, (off + 3) & ~3)
    velocity, off = _double_sequence(data, e, off)
    effort, _ = _double_sequence(data, e, off)
    return JointStateView(stamp, frame, tuple(names), position, velocity, effort)


def decode_joint_state(data: bytes) -> JointStateView:
    """sensor_msgs/JointState with any names and array lengths."""
    try:
        return _decode_joint_state(_bytes(data))
    except _ERRORS as exc:
        raise _fail("JointState", exc) from None


class JointStateDecoder:
    """sensor_msgs/JointState with known names: a few microseconds when the name section is as expected.

    The name section starts 4-aligned after the frame_id, so its bytes (zero padding assumed) do
    not depend on the frame_id length; only its offset does. It is compared with one slice
    (and, if the writer left garbage in the padding, once more with the padding masked out).
    When all three arrays have one element per name (the usual state message), their counts are
    read with one unpack and the values with one np.frombuffer, sliced. Anything else goes
    through :func:`decode_joint_state`, and names other than the expected ones raise
    :class:`CdrError`."""

    __slots__ = ("_counts", "_mask", "_regular", "_section", "_section_int", "_size", "_tail", "names")

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)
        section, mask = _name_section(self.names)
        self._section = section
        self._size = len(section)
        self._mask = int.from_bytes(mask, "little")
        self._section_int = int.from_bytes(section, "little")
        n = len(self.names)
        self._counts = (n, n, n) if n else None  # empty arrays are not aligned: no fixed layout
        # The three counts, by the padding (0 or 4) between the position count and its values.
        # After a non-empty float64[] the next count is 8-aligned, so 4 bytes of padding follow it.
        self._regular = {pad: struct.Struct(f"<I{pad}x{8 * n}xI{4 + 8 * n}xI") for pad in (0, 4)}
        self._tail = 4 + 8 * (3 * n + 2)  # bytes from the position count to the end, without its padding

    def decode(self, data: bytes) -> JointStateView:
        """The message, checked to carry exactly the expected names in order."""
        if type(data) is not bytes:
            data = bytes(data)
        try:
            if data[:2] == b"\x00\x01":
                sec, nsec, n = _LE_STAMP_LEN.unpack_from(data, 4)
                end = 16 + n
                start = (end + 3) & ~3
                off = start + self._size
                section = data[start:off]
                if (
                    section == self._section
                    or (
                        len(section) == self._size
                        and int.from_bytes(section, "little") & self._mask == self._section_int
                    )
                ) and (n == 0 or data[end - 1] == 0):
                    frame = str(data[16 : end - 1], "utf-8") if n > 1 else ""
                    pad = -off & 7  # off is 4-aligned, so this is 4 when off is 8-aligned in the payload
                    if (
                        len(data) - off >= self._tail + pad
                        and self._regular[pad].unpack_from(data, off) == self._counts
                    ):
                        k = self._counts[0]
                        values = np.frombuffer(data, _LE_F8, 3 * k + 2, off + 4 + pad)
                        position, velocity, effort = values[:k], values[k + 1 : 2 * k + 1], values[2 * k + 2 :]
                    else:
                        position, off = _double_sequence(data, "<", off)
                        velocity, off = _double_sequence(data, "<", off)
                        effort, _ = _double_sequence(data, "<", off)
                    return JointStateView(sec * _NS + nsec, frame, self.names, position, velocity, effort)
        except _ERRORS:
            pass  # the general decoder says what is wrong
        view = decode_joint_state(data)
        if view.names != self.names:
            raise CdrError(f"JointState names {list(view.names)} differ from the expected {list(self.names)}")
        return view


def _stamped_doubles(data: bytes, count: int) -> tuple[int, str, np.ndarray]:
    """Header followed by ``count`` float64 (Pose, Twist, Wrench, Point)."""
    e = _endian(data)
    stamp, frame, off = _header(data, e)
    off += (4 - off) & 7
    return stamp, frame, _doubles(data, e, off, count)


def _stamped_decoder(kind: str, count: int, view: Callable[[int, str, np.ndarray], Any]) -> Callable[[bytes], Any]:
    """A decoder of geometry_msgs/``kind``: a header, then ``count`` float64 made into ``view``."""

    def decode(data: bytes) -> Any:
        try:
            stamp, frame, values = _stamped_doubles(_bytes(data), count)
        except _ERRORS as exc:
            raise _fail(kind, exc) from None
        return view(stamp, frame, values)

    decode.__doc__ = f"geometry_msgs/{kind}."
    return decode


decode_pose_stamped: Callable[[bytes], PoseView] = _stamped_decoder(
    "PoseStamped", 7, lambda stamp, frame, v: PoseView(stamp, frame, v[:3], v[3:])
)
decode_twist_stamped: Callable[[bytes], TwistView] = _stamped_decoder(
    "TwistStamped", 6, lambda stamp, frame, v: TwistView(stamp, frame, v[:3], v[3:])
)
decode_wrench_stamped: Callable[[bytes], WrenchView] = _stamped_decoder(
    "WrenchStamped", 6, lambda stamp, frame, v: WrenchView(stamp, frame, v[:3], v[3:])
)
decode_point_stamped: Callable[[bytes], PointView] = _stamped_decoder("PointStamped", 3, PointView)


def decode_image(data: bytes | bytearray | memoryview) -> ImageView:
    """sensor_msgs/Image without copying the pixels: ``data`` is a uint8 view of the given buffer
    (read-only if it is ``bytes``; aliases a writable buffer such as a bytearray)."""
    try:
        buf = data if type(data) is bytes else memoryview(data).cast("B")
        e = _endian(buf if type(buf) is bytes else bytes(buf[:4]))
        u32 = _U32[e]
        stamp, frame, off = _header(buf, e)
        off = (off + 3) & ~3
        height, width = _IMAGE_DIMS[e].unpack_from(buf, off)
        encoding, off = _string(buf, off + 8, u32, "encoding")
        is_bigendian = buf[off]
        off = (off + 4) & ~3
        (step,) = u32.unpack_from(buf, off)
        (count,) = u32.unpack_from(buf, off + 4)
        off += 8
        if off + count > len(buf):
            raise CdrError(f"{count} data bytes at offset {off} run past the end ({len(buf)} bytes)")
        pixels = np.frombuffer(buf, np.uint8, count, off)
    except _ERRORS as exc:
        raise _fail("Image", exc) from None
    return ImageView(stamp, frame, height, width, encoding, is_bigendian, step, pixels)


# ---------------------------------------------------------------------------------------------- encoding


def _cdr_string(text: str, what: str) -> bytes:
    """Length (with NUL), UTF-8 bytes, NUL; unpadded."""
    try:
        raw = text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise CdrError(f"{what} {text!r} is not encodable as UTF-8 ({exc})") from None
    if b"\x00" in raw:
        raise CdrError(f"{what} {text!r} contains a NUL character, which CDR strings cannot carry")
    return struct.pack("<I", len(raw) + 1) + raw + b"\x00"


def _pad4(raw: bytes) -> bytes:
    return raw + bytes(-len(raw) & 3)


def _name_section(names: Sequence[str]) -> tuple[bytes, bytes]:
    """The name count and strings, zero-padded to 4, and a mask that is 0xff where bytes are not padding.

    The section always starts 4-aligned, so its bytes do not depend on the frame_id length."""
    section = bytearray(struct.pack("<I", len(names)))
    mask = bytearray(b"\xff" * 4)
    for name in names:
        raw = _cdr_string(name, "joint name")
        section += _pad4(raw)
        mask += b"\xff" * len(raw) + bytes(-len(raw) & 3)
    return bytes(section), bytes(mask)


def _split_stamp(stamp: int) -> tuple[int, int]:
    if not isinstance(stamp, int | np.integer):
        raise CdrError(f"stamp must be int nanoseconds, not {type(stamp).__name__}")
    sec, nsec = divmod(int(stamp), _NS)
    if not -(2**31) <= sec < 2**31:
        raise CdrError(f"stamp {stamp} ns is outside the int32 seconds range of builtin_interfaces/Time")
    return sec, nsec


def _encode_fail(kind: str, exc: Exception) -> CdrError:
    return CdrError(f"{kind}: cannot encode ({type(exc).__name__}: {exc})")


class JointStateEncoder:
    """sensor_msgs/JointState with fixed names and frame_id; one struct per array-length combination."""

    __slots__ = ("_prefix", "_structs", "frame_id", "names")

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        self.names = tuple(names)
        self.frame_id = frame_id
        # Everything between the stamp and the position count is constant.
        self._prefix = _pad4(_cdr_string(frame_id, "frame_id")) + _name_section(self.names)[0]
        self._structs: dict[tuple[int, int, int], struct.Struct] = {}

    def _struct(self, key: tuple[int, int, int]) -> struct.Struct:
        fmt = f"<4siI{len(self._prefix)}s"
        off = 12 + len(self._prefix)
        for count in key:
            fmt += "I"
            off += 4
            if count:
                pad = (4 - off) & 7
                fmt += f"{pad}x{count}d"
                off += pad + 8 * count
        packer = struct.Struct(fmt)
        if len(self._structs) < _STRUCT_CACHE_SIZE:
            self._structs[key] = packer
        return packer

    def encode(
        self,
        stamp_ns: int,
        position: Sequence[float] | np.ndarray = (),
        velocity: Sequence[float] | np.ndarray = (),
        effort: Sequence[float] | np.ndarray = (),
    ) -> bytes:
        """The message bytes; each array may have any length (numpy arrays or sequences of floats)."""
        try:
            sec, nsec = divmod(stamp_ns, _NS)
            if type(position) is np.ndarray:
                position = position.tolist()
            if type(velocity) is np.ndarray:
                velocity = velocity.tolist()
            if type(effort) is np.ndarray:
                effort = effort.tolist()
            key = (len(position), len(velocity), len(effort))
            packer = self._structs.get(key) or self._struct(key)
            return packer.pack(
                _ENCAP_LE, sec, nsec, self._prefix, key[0], *position, key[1], *velocity, key[2], *effort
            )
        except (struct.error, TypeError, ValueError) as exc:
            _split_stamp(stamp_ns)  # a clearer message if the stamp is the problem
            raise _encode_fail("JointState", exc) from None


@dataclass(slots=True, frozen=True)
class _FramedStruct:
    """A packer for one frame_id and that frame_id's CDR string."""

    packer: struct.Struct
    frame: bytes


class _StampedDoublesEncoder:
    """Header with a fixed frame_id followed by a fixed number of float64."""

    __slots__ = ("_structs", "frame_id")
    _COUNT = 0
    _KIND = ""

    def __init__(self, frame_id: str = "") -> None:
        self.frame_id = frame_id
        self._structs: dict[str, _FramedStruct] = {frame_id: self._struct(frame_id)}

    def _struct(self, frame_id: str) -> _FramedStruct:
        raw = _cdr_string(frame_id, "frame_id")
        pad = (4 - (12 + len(raw))) & 7
        packer = struct.Struct(f"<4siI{len(raw)}s{pad}x{self._COUNT}d")
        return _FramedStruct(packer, raw)

    def _packer(self, frame_id: str | None) -> _FramedStruct:
        if frame_id is None:
            frame_id = self.frame_id
        packer = self._structs.get(frame_id)
        if packer is None:
            packer = self._struct(frame_id)
            if len(self._structs) < _STRUCT_CACHE_SIZE:
                self._structs[frame_id] = packer
        return packer

    def _pack(self, stamp_ns: int, frame_id: str | None, values: list[float]) -> bytes:
        if len(values) != self._COUNT:
            raise CdrError(f"{self._KIND}: expected {self._COUNT} values in all, got {len(values)}")
        framed = self._packer(frame_id)
        try:
            sec, nsec = divmod(stamp_ns, _NS)
            return framed.packer.pack(_ENCAP_LE, sec, nsec, framed.frame, *values)
        except (struct.error, TypeError, ValueError) as exc:
            _split_stamp(stamp_ns)
            raise _encode_fail(self._KIND, exc) from None


def _three(values: Sequence[float] | np.ndarray, what: str, size: int = 3) -> list[float]:
    values = values.tolist() if type(values) is np.ndarray else list(values)
    if len(values) != size:
        raise CdrError(f"{what} must have {size} elements, got {len(values)}")
    return values


class PoseStampedEncoder(_StampedDoublesEncoder):
    """geometry_msgs/PoseStamped with a fixed frame_id."""

    __slots__ = ()
    _COUNT = 7
    _KIND = "PoseStamped"

    def encode(
        self,
        stamp_ns: int,
        position: Sequence[float] | np.ndarray,
        orientation_xyzw: Sequence[float] | np.ndarray,
    ) -> bytes:
        """The message bytes; orientation is x, y, z, w."""
        return self._pack(stamp_ns, None, _three(position, "position") + _three(orientation_xyzw, "orientation", 4))


class _VectorPairEncoder(_StampedDoublesEncoder):
    """A header and two 3-vectors (Twist: linear, angular; Wrench: force, torque)."""

    __slots__ = ()
    _COUNT = 6

    def encode(
        self,
        stamp_ns: int,
        first: Sequence[float] | np.ndarray,
        second: Sequence[float] | np.ndarray,
        frame_id: str | None = None,
    ) -> bytes:
        """The message bytes, in ``frame_id`` if given, else the constructor's frame."""
        return self._pack(stamp_ns, frame_id, _three(first, "first vector") + _three(second, "second vector"))


class TwistStampedEncoder(_VectorPairEncoder):
    """geometry_msgs/TwistStamped: ``encode(stamp_ns, linear, angular)``."""

    __slots__ = ()
    _KIND = "TwistStamped"


class WrenchStampedEncoder(_VectorPairEncoder):
    """geometry_msgs/WrenchStamped: ``encode(stamp_ns, force, torque, frame_id=None)``; the frame changes at
    run time (tool_tip / lwr_link_4)."""

    __slots__ = ()
    _KIND = "WrenchStamped"


class PointStampedEncoder(_StampedDoublesEncoder):
    """geometry_msgs/PointStamped with a fixed frame_id."""

    __slots__ = ()
    _COUNT = 3
    _KIND = "PointStamped"

    def encode(self, stamp_ns: int, point: Sequence[float] | np.ndarray) -> bytes:
        """The message bytes."""
        return self._pack(stamp_ns, None, _three(point, "point"))


def encode_clock(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    sec, nsec = _split_stamp(stamp_ns)
    return _CLOCK.pack(_ENCAP_LE, sec, nsec)


def encode_image(
    stamp_ns: int,
    frame_id: str,
    height: int,
    width: int,
    encoding: str,
    step: int,
    data: bytes | bytearray | memoryview | np.ndarray,
    is_bigendian: int = 0,
) -> bytes:
    """sensor_msgs/Image; the pixels are copied once (twice if ``data`` is a non-contiguous array).

    ``data`` must hold ``height * step`` bytes, as every Image consumer assumes."""
    sec, nsec = _split_stamp(stamp_ns)
    if isinstance(data, np.ndarray):
        pixels = memoryview(np.ascontiguousarray(data).reshape(-1).view(np.uint8))
    else:
        pixels = memoryview(data).cast("B")
    if len(pixels) != height * step:
        raise CdrError(f"Image: {len(pixels)} data bytes, but height * step = {height} * {step} = {height * step}")
    frame = _cdr_string(frame_id, "frame_id")
    enc = _cdr_string(encoding, "encoding")
    pad1 = -(12 + len(frame)) & 3
    pad2 = -(12 + len(frame) + pad1 + 8 + len(enc) + 1) & 3
    try:
        head = struct.pack(
            f"<4siI{len(frame)}s{pad1}xII{len(enc)}sB{pad2}xII",
            _ENCAP_LE,
            sec,
            nsec,
            frame,
            height,
            width,
            enc,
            is_bigendian,
            step,
            len(pixels),
        )
    except struct.error as exc:
        raise _encode_fail("Image", exc) from None
    return b"".join((head, pixels))
