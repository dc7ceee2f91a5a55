"""The ROS 2 message types of ``lookout-deploy ros2`` as ``rosbags`` (pure Python) knows them:
the Jazzy standard types plus the teams' definitions pinned in ``deploy/ros2/msg/`` (origin in
``deploy/ros2/msg/ORIGIN.md``). ``rosbags`` is the byte and hash oracle: it writes CDR and
computes REP-2016 ``RIHS01_`` hashes from the definitions alone.

Run as a script to rewrite ``deploy/tests/fixtures/ros2/golden.json`` (the Rust golden test's
input); ``test_golden.py`` checks the committed file is what this module writes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[2]
PINNED = REPO_ROOT / "deploy" / "ros2" / "msg"
GOLDEN = REPO_ROOT / "deploy" / "tests" / "fixtures" / "ros2" / "golden.json"

_NUMPY = {"float64": np.float64, "float32": np.float32, "uint8": np.uint8, "int32": np.int32, "uint32": np.uint32}


def typestore():
    """Jazzy's types with the pinned definitions registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    added: dict[str, Any] = {}
    for path in sorted(PINNED.glob("*/msg/*.msg")):
        added.update(get_types_from_msg(path.read_text(), f"{path.parts[-3]}/msg/{path.stem}"))
    store.register(added)
    return store


def build(store, typename: str, value: dict) -> Any:
    """A rosbags message of ``typename`` from a dict of its fields (nested dicts, lists)."""
    from rosbags.typesys.base import Nodetype

    _, fields = store.fielddefs[typename]
    kwargs = {}
    for name, (kind, desc) in fields:
        v = value[name]
        if kind == Nodetype.NAME:
            kwargs[name] = build(store, desc, v)
        elif kind == Nodetype.BASE:
            kwargs[name] = v
        else:
            (inner_kind, inner), _size = desc
            if inner_kind == Nodetype.NAME:
                kwargs[name] = [build(store, inner, x) for x in v]
            elif inner[0] == "string":
                kwargs[name] = list(v)
            else:
                kwargs[name] = np.array(v, dtype=_NUMPY[inner[0]])
    return store.types[typename](**kwargs)


def _stamp(sec: int, nanosec: int, frame: str) -> dict:
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame}


def _pose(x: float, y: float, z: float, q=(0.0, 0.0, 0.0, 1.0)) -> dict:
    return {"position": {"x": x, "y": y, "z": z}, "orientation": dict(zip("xyzw", q))}


#: One value of every message the node reads or writes, with odd lengths and mixed widths so
#: that CDR's alignment shows.
CASES: dict[str, dict] = {
    "sensor_msgs/msg/JointState": {"header": _stamp(12, 345, "base_link"), "name": ["head_yaw_joint", "head_pitch_joint"], "position": [0.25, -0.5], "velocity": [], "effort": [1.5]},
    "geometry_msgs/msg/PoseWithCovarianceStamped": {"header": _stamp(-3, 999_999_999, "map"), "pose": {"pose": _pose(1.0, -2.5, 0.0, (0.0, 0.0, 0.38268343236, 0.92387953251)), "covariance": [float(i) / 8 for i in range(36)]}},
    "geometry_msgs/msg/PoseArray": {"header": _stamp(7, 1, "base_footprint"), "poses": [_pose(1.5, 0.25, 0.0), _pose(-0.5, 2.0, 0.1, (0.0, 0.0, 0.0, 0.0))]},
    "std_msgs/msg/Float64MultiArray": {"layout": {"dim": [{"label": "joints", "size": 2, "stride": 2}], "data_offset": 0}, "data": [0.5, 0.125]},
    "trajectory_msgs/msg/JointTrajectory": {"header": _stamp(0, 0, ""), "joint_names": ["head_yaw_joint", "head_pitch_joint"], "points": [{"positions": [0.5, 0.2], "velocities": [0.0, 0.0], "accelerations": [], "effort": [], "time_from_start": {"sec": 0, "nanosec": 377_964_473}}]},
    "bitbots_msgs/msg/JointCommand": {"header": _stamp(100, 5, ""), "from_hcm": False, "joint_names": ["HeadPan", "HeadTilt"], "positions": [0.5, -0.2], "velocities": [8.17, 8.17], "accelerations": [14.0, 14.0], "max_torques": [10.0, 10.0], "kp": [], "kd": []},
    "bitbots_msgs/msg/HeadMode": {"head_mode": 5},
    "soccer_vision_3d_msgs/msg/BallArray": {"header": _stamp(9, 100, "base_footprint"), "balls": [{"center": {"x": 2.0, "y": -0.5, "z": 0.0765}, "confidence": {"confidence": 0.75}}]},
    "soccer_vision_3d_msgs/msg/RobotArray": {"header": _stamp(9, 100, "base_footprint"), "robots": [{"bb": {"center": _pose(3.0, 1.0, 0.5), "size": {"x": 0.5, "y": 0.5, "z": 1.0}}, "attributes": {"player_number": 2, "team": 2, "state": 1, "facing": 3}, "confidence": {"confidence": -1.0}}]},
}


def golden() -> dict:
    """Every case's type hash, value and CDR bytes (with the encapsulation header), as hex."""
    store = typestore()
    out = {}
    for typename, value in CASES.items():
        cdr = store.serialize_cdr(build(store, typename, value), typename, little_endian=True)
        out[typename] = {"hash": store.hash_rihs01(typename), "value": value, "cdr_hex": bytes(cdr).hex()}
    return out


if __name__ == "__main__":
    GOLDEN.parent.mkdir(parents=True, exist_ok=True)
    GOLDEN.write_text(json.dumps(golden(), indent=1) + "\n")
    print(f"wrote {GOLDEN}")
