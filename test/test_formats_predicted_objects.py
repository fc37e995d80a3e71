"""PredictedObjects written and read as CDR bytes (formats.predicted_objects_cdr) against rosbags' own
serializer: the same bytes for random messages of odd sizes (paths of 0-31 poses, 0-3 classes,
footprints of 0-5 points, frame ids of any length), the same values back; bad bytes refused."""

from __future__ import annotations

import numpy as np
import pytest

from cpt_predictor.formats.predicted_objects_cdr import (
    PREDICTED_OBJECTS_TYPE,
    CdrError,
    ObjectRecord,
    PathRecord,
    PredictedObjectsRecord,
    decode,
    encode,
)
from cpt_predictor.ros.custom_types import typestore

STORE = typestore()


def _random_message(rng: np.random.Generator, n_objects: int) -> PredictedObjectsRecord:
    objects = []
    for _ in range(n_objects):
        paths = [PathRecord(rng.normal(size=(int(rng.integers(0, 32)), 7)), (int(rng.integers(0, 3)),
                            int(rng.integers(0, 10**9))), float(rng.random())) for _ in range(int(rng.integers(0, 4)))]
        objects.append(ObjectRecord(
            uuid=rng.integers(0, 256, 16).astype(np.uint8).tobytes(), existence_probability=float(rng.random()),
            classification=[(int(rng.integers(0, 12)), float(rng.random())) for _ in range(int(rng.integers(0, 4)))],
            pose=rng.normal(size=7), pose_covariance=rng.normal(size=36), twist=rng.normal(size=6),
            twist_covariance=rng.normal(size=36), accel=rng.normal(size=6), accel_covariance=rng.normal(size=36),
            paths=paths, shape_type=int(rng.integers(0, 3)),
            footprint=rng.normal(size=(int(rng.integers(0, 6)), 3)).astype(np.float32), dimensions=rng.normal(size=3)))
    return PredictedObjectsRecord(int(rng.integers(0, 2**31)), int(rng.integers(0, 10**9)),
                                  "m" * int(rng.integers(0, 9)), objects)


def _rosbags_message(rec: PredictedObjectsRecord):
    t = STORE.types
    v3 = t["geometry_msgs/msg/Vector3"]

    def pose(a):
        return t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=a[0], y=a[1], z=a[2]),
                                           orientation=t["geometry_msgs/msg/Quaternion"](x=a[3], y=a[4], z=a[5],
                                                                                         w=a[6]))

    def twist(cls, a):
        return cls(linear=v3(x=a[0], y=a[1], z=a[2]), angular=v3(x=a[3], y=a[4], z=a[5]))

    objs = []
    for o in rec.objects:
        kin = t["autoware_perception_msgs/msg/PredictedObjectKinematics"](
            initial_pose_with_covariance=t["geometry_msgs/msg/PoseWithCovariance"](pose=pose(o.pose),
                                                                                   covariance=o.pose_covariance),
            initial_twist_with_covariance=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=twist(t["geometry_msgs/msg/Twist"], o.twist), covariance=o.twist_covariance),
            initial_acceleration_with_covariance=t["geometry_msgs/msg/AccelWithCovariance"](
                accel=twist(t["geometry_msgs/msg/Accel"], o.accel), covariance=o.accel_covariance),
            predicted_paths=[t["autoware_perception_msgs/msg/PredictedPath"](
                path=[pose(q) for q in p.poses], time_step=t["builtin_interfaces/msg/Duration"](
                    sec=p.time_step[0], nanosec=p.time_step[1]), confidence=p.confidence) for p in o.paths])
        shape = t["autoware_perception_msgs/msg/Shape"](type=o.shape_type, footprint=t["geometry_msgs/msg/Polygon"](
            points=[t["geometry_msgs/msg/Point32"](x=float(q[0]), y=float(q[1]), z=float(q[2])) for q in o.footprint]),
            dimensions=v3(x=o.dimensions[0], y=o.dimensions[1], z=o.dimensions[2]))
        objs.append(t["autoware_perception_msgs/msg/PredictedObject"](
            object_id=t["unique_identifier_msgs/msg/UUID"](uuid=np.frombuffer(o.uuid, dtype=np.uint8)),
            existence_probability=o.existence_probability,
            classification=[t["autoware_perception_msgs/msg/ObjectClassification"](label=lb, probability=p)
                            for lb, p in o.classification], kinematics=kin, shape=shape))
    header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=rec.sec, nanosec=rec.nanosec),
                                      frame_id=rec.frame_id)
    return t[PREDICTED_OBJECTS_TYPE](header=header, objects=objs)


@pytest.mark.parametrize("seed", range(12))
def test_the_bytes_are_rosbags_bytes_and_read_back(seed):
    rng = np.random.default_rng(seed)
    rec = _random_message(rng, int(rng.integers(0, 6)))
    data = encode(rec)
    assert data == bytes(STORE.serialize_cdr(_rosbags_message(rec), PREDICTED_OBJECTS_TYPE))
    back = decode(data)
    assert encode(back) == data
    assert (back.sec, back.nanosec, back.frame_id, len(back.objects)) == (rec.sec, rec.nanosec, rec.frame_id,
                                                                          len(rec.objects))
    for a, b in zip(rec.objects, back.objects, strict=True):
        assert a.uuid == b.uuid and len(a.paths) == len(b.paths)
        np.testing.assert_array_equal(a.pose, b.pose)
        for p, q in zip(a.paths, b.paths, strict=True):
            np.testing.assert_array_equal(p.poses, q.poses)


def test_bad_bytes_are_refused():
    data = encode(_random_message(np.random.default_rng(1), 3))
    for bad in (data[:len(data) // 2], data[:3], b"\x01\x00\x00\x00" + data[4:], data[:8] + b"\xff\xff\xff\x7f"):
        with pytest.raises(CdrError):
            decode(bad)
