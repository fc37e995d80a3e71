"""``autoware_perception_msgs/msg/PredictedObjects`` as CDR bytes, written and read with numpy (no ROS import).

The node publishes every tracked object of every frame; built as message objects (rclpy's or
rosbags') a frame of 200 objects costs 60-150 ms in Python, written here a few milliseconds
(``test/test_formats_predicted_objects.py`` checks the bytes against rosbags' serializer, field by
field through its deserializer, for odd sizes and alignments).  The companion mode reads an
upstream ``PredictedObjects`` with :func:`decode` and writes it back with :func:`encode`: an object
that is not changed is written from exactly the values it was read with, so it comes out as the
same message (the same bytes wherever its offset modulo 8 is the same).

Layout (XCDR1 little endian: a 4-byte encapsulation header ``00 01 00 00``, then every primitive
aligned to its size relative to the end of that header):

* ``std_msgs/Header``: ``int32 sec, uint32 nanosec, string frame_id``;
* ``PredictedObject[] objects``, each: ``uint8[16] uuid``, ``float32 existence_probability``,
  ``ObjectClassification[] classification`` (``uint8 label, float32 probability``), the kinematics
  (``PoseWithCovariance``: 7 + 36 float64; ``TwistWithCovariance``, ``AccelWithCovariance``: 6 + 36
  float64; ``PredictedPath[]``: ``Pose[] path`` (7 float64 each), ``Duration time_step`` (int32,
  uint32), ``float32 confidence``), ``Shape`` (``uint8 type``, ``Polygon footprint``: ``Point32[]``
  of 3 float32, ``Vector3 dimensions``: 3 float64).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

#: CDR encapsulation header, little endian.
CDR_LE = b"\x00\x01\x00\x00"
#: The message type.
PREDICTED_OBJECTS_TYPE = "autoware_perception_msgs/msg/PredictedObjects"
#: Float64s of a kinematics' pose, twist and acceleration with their covariances (contiguous in CDR).
_KINEMATICS = 7 + 36 + 6 + 36 + 6 + 36
#: ``Shape.type`` values.
BOUNDING_BOX, CYLINDER, POLYGON = 0, 1, 2


class CdrError(ValueError):
    """Bytes that are not a PredictedObjects message (cut short, big endian, a length past the end)."""


@dataclass
class PathRecord:
    """A ``PredictedPath``: poses (n, 7: x, y, z, qx, qy, qz, qw), the step (sec, nanosec), the confidence."""

    poses: np.ndarray
    time_step: tuple[int, int]
    confidence: float


@dataclass
class ObjectRecord:
    """A ``PredictedObject``'s values, as read or to be written."""

    uuid: bytes
    existence_probability: float = 1.0
    #: (label, probability) per ``ObjectClassification``.
    classification: list[tuple[int, float]] = field(default_factory=list)
    #: x, y, z, qx, qy, qz, qw of the initial pose and its covariance (36).
    pose: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]))
    pose_covariance: np.ndarray = field(default_factory=lambda: np.zeros(36))
    #: linear x, y, z, angular x, y, z of the initial twist, and its covariance.
    twist: np.ndarray = field(default_factory=lambda: np.zeros(6))
    twist_covariance: np.ndarray = field(default_factory=lambda: np.zeros(36))
    accel: np.ndarray = field(default_factory=lambda: np.zeros(6))
    accel_covariance: np.ndarray = field(default_factory=lambda: np.zeros(36))
    paths: list[PathRecord] = field(default_factory=list)
    shape_type: int = BOUNDING_BOX
    #: (k, 3) float32 footprint points.
    footprint: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.float32))
    dimensions: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class PredictedObjectsRecord:
    """A whole message: the header's stamp and frame, the objects."""

    sec: int
    nanosec: int
    frame_id: str
    objects: list[ObjectRecord]


_ZEROS = bytes(8)
_U32 = struct.Struct("<I")
_F32_U32 = struct.Struct("<fI")
_CLASS = struct.Struct("<B3xf")  # ObjectClassification at a 4-aligned offset: label, 3 bytes of padding, probability
_STEP = struct.Struct("<iIf")
_HEADER = struct.Struct("<iII")


def _write_object(buf: bytearray, o: ObjectRecord) -> None:
    """Append one PredictedObject (``buf`` holds the encapsulation header: offsets are ``len(buf) - 4``)."""
    if len(o.uuid) != 16:
        raise ValueError(f"object UUID has {len(o.uuid)} bytes, expected 16")
    buf += o.uuid
    buf += _ZEROS[:-(len(buf) - 4) % 4]
    buf += _F32_U32.pack(o.existence_probability, len(o.classification))
    for label, p in o.classification:
        buf += _CLASS.pack(label, p)
    buf += _ZEROS[:-(len(buf) - 4) % 8]
    buf += np.concatenate((o.pose, o.pose_covariance, o.twist, o.twist_covariance, o.accel, o.accel_covariance),
                          dtype="<f8").tobytes()
    buf += _U32.pack(len(o.paths))  # (8-aligned after 127 float64)
    for p in o.paths:
        buf += _ZEROS[:-(len(buf) - 4) % 4]
        buf += _U32.pack(len(p.poses))
        if len(p.poses):
            buf += _ZEROS[:-(len(buf) - 4) % 8]
            buf += np.ascontiguousarray(p.poses, dtype="<f8").tobytes()
        buf += _ZEROS[:-(len(buf) - 4) % 4]
        buf += _STEP.pack(p.time_step[0], p.time_step[1], p.confidence)
    buf.append(o.shape_type)
    buf += _ZEROS[:-(len(buf) - 4) % 4]
    buf += _U32.pack(len(o.footprint))
    if len(o.footprint):
        buf += np.ascontiguousarray(o.footprint, dtype="<f4").tobytes()
    buf += _ZEROS[:-(len(buf) - 4) % 8]
    buf += np.ascontiguousarray(o.dimensions, dtype="<f8").tobytes()


def encode(msg: PredictedObjectsRecord) -> bytes:
    """The CDR bytes of a PredictedObjects message (publishable raw with rclpy's ``Publisher.publish``)."""
    buf = bytearray(CDR_LE)
    frame = msg.frame_id.encode("utf-8")
    buf += _HEADER.pack(msg.sec, msg.nanosec, len(frame) + 1)
    buf += frame
    buf.append(0)
    buf += _ZEROS[:-(len(buf) - 4) % 4]
    buf += _U32.pack(len(msg.objects))
    for o in msg.objects:
        _write_object(buf, o)
    return bytes(buf)


class _Reader:
    __slots__ = ("data", "pos")

    def __init__(self, data: bytes) -> None:
        if len(data) < 4 or data[:2] != b"\x00\x01":
            raise CdrError("not little-endian CDR (encapsulation header " + data[:4].hex() + ")")
        self.data, self.pos = data, 4

    def align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def unpack(self, fmt: str, size: int) -> tuple:
        if self.pos + size > len(self.data):
            raise CdrError(f"message cut short at byte {self.pos} (needs {size} more)")
        out = struct.unpack_from(fmt, self.data, self.pos)
        self.pos += size
        return out

    def u32(self) -> int:
        self.align(4)
        return self.unpack("<I", 4)[0]

    def f64s(self, n: int) -> np.ndarray:
        self.align(8)
        if self.pos + 8 * n > len(self.data):
            raise CdrError(f"message cut short at byte {self.pos} (needs {8 * n} more)")
        a = np.frombuffer(self.data, dtype="<f8", count=n, offset=self.pos)  # a read-only view of the bytes
        self.pos += 8 * n
        return a

    def count(self, element_size: int) -> int:
        n = self.u32()
        if n * element_size > len(self.data) - self.pos:
            raise CdrError(f"a sequence of {n} elements at byte {self.pos} runs past the end")
        return n


def _read_object(r: _Reader) -> ObjectRecord:
    uuid = bytes(r.unpack("16s", 16)[0])
    r.align(4)
    existence, = r.unpack("<f", 4)
    classification = []
    for _ in range(r.count(8)):
        r.align(4)
        label, = r.unpack("<B", 1)
        r.align(4)
        p, = r.unpack("<f", 4)
        classification.append((label, p))
    k = r.f64s(_KINEMATICS)  # pose, twist, accel with their covariances: 127 float64 in a row
    o = ObjectRecord(uuid, existence, classification, k[0:7], k[7:43], k[43:49], k[49:85], k[85:91], k[91:127])
    for _ in range(r.count(12)):
        n = r.count(56)
        poses = r.f64s(7 * n).reshape(n, 7) if n else np.zeros((0, 7))
        r.align(4)
        sec, nanosec, confidence = r.unpack("<iIf", 12)
        o.paths.append(PathRecord(poses, (sec, nanosec), confidence))
    o.shape_type, = r.unpack("<B", 1)
    k = r.count(12)
    if k:
        o.footprint = np.frombuffer(r.data, dtype="<f4", count=3 * k, offset=r.pos).reshape(k, 3)
        r.pos += 12 * k
    o.dimensions = r.f64s(3)
    return o


def decode(data: bytes) -> PredictedObjectsRecord:
    """The values of a PredictedObjects message's CDR bytes; :class:`CdrError` for bytes that are not one."""
    r = _Reader(bytes(data))
    sec, nanosec, n = r.unpack("<iII", 12)
    if n == 0 or r.pos + n > len(r.data):
        raise CdrError("header frame_id string is malformed")
    frame_id = r.data[r.pos:r.pos + n - 1].decode("utf-8", errors="replace")
    r.pos += n
    objects = [_read_object(r) for _ in range(r.count(16))]
    if r.pos > len(r.data):
        raise CdrError("message cut short")
    return PredictedObjectsRecord(sec, nanosec, frame_id, objects)
