"""Writes the bundled example log: the planar arm of
`python/tests/mujoco_scenes.py` simulated in MuJoCo, its fore link driven into
a fixed edge and kept sliding along it, recorded as a ROS 2 MCAP by the real
writer (`mcap-ros2-support`):

- `/joint_states` `sensor_msgs/msg/JointState` at 500 Hz (header stamps; an
  extra `gripper` joint the URDF does not have, as real drivers publish);
- `/contact` `std_msgs/msg/Bool`, MuJoCo's contact flag;
- `/ground_truth/contact` `geometry_msgs/msg/PointStamped`, MuJoCo's contact
  point in the `fore` link frame.

Run: `python examples/arm/make_log.py` (writes `arm.urdf` and `arm.mcap` here).

`python examples/arm/make_log.py --messages N --out PATH` writes a long log for
benchmarks: the same second of motion cycled, N joint states and N contact
flags at 500 Hz with stamps running on, encoded straight to CDR (about 300,000
messages a second, where the ROS 2 writer's serializer manages 20,000).
"""

from __future__ import annotations

import argparse
import struct
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "python" / "tests"))

import mujoco_scenes  # noqa: E402
from mcap_ros2.writer import Writer  # noqa: E402

HEADER = """================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
JOINT_STATE = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
""" + HEADER
BOOL = "bool data\n"
POINT = """================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
"""
POINT_STAMPED = """std_msgs/Header header
geometry_msgs/Point point
""" + HEADER + POINT
T0_NS = 1_700_000_000_000_000_000  # a wall-clock start, as in a real recording


def stamp(t: float) -> dict:
    ns = T0_NS + int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def write(path: Path, duration: float = 1.0, with_velocity: bool = True, compression: str = "zstd") -> None:
    """`compression` of the chunks: "zstd", "lz4" or "none"."""
    from mcap.writer import CompressionType

    run = mujoco_scenes.simulate("edge", duration=duration, sample_every=4)
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType[compression.upper()])
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        bl = w.register_msgdef("std_msgs/msg/Bool", BOOL)
        ps = w.register_msgdef("geometry_msgs/msg/PointStamped", POINT_STAMPED)
        for k, t in enumerate(run.t):
            ns = T0_NS + int(round(t * 1e9))
            msg = {
                "header": {"stamp": stamp(t), "frame_id": ""},
                "name": ["shoulder", "elbow", "gripper"],
                "position": [float(run.q[k, 0]), float(run.q[k, 1]), 0.0],
                "velocity": [float(run.qd[k, 0]), float(run.qd[k, 1]), 0.0] if with_velocity else [],
                "effort": [],
            }
            w.write_message("/joint_states", js, msg, log_time=ns, sequence=k)
            w.write_message("/contact", bl, {"data": bool(run.in_contact[k])}, log_time=ns, sequence=k)
            if run.in_contact[k]:
                p = run.contact_link[k]
                w.write_message(
                    "/ground_truth/contact", ps,
                    {"header": {"stamp": stamp(t), "frame_id": "fore"},
                     "point": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}},
                    log_time=ns, sequence=k,
                )
        w.finish()


def write_json(path: Path, duration: float = 0.5) -> None:
    """The same log with JSON-encoded messages (`jsonschema` schemas), as
    written by bridges that do not speak CDR."""
    import json

    from mcap.writer import Writer as McapWriter

    run = mujoco_scenes.simulate("edge", duration=duration, sample_every=4)
    with open(path, "wb") as f:
        w = McapWriter(f)
        w.start("", "make_log.py")
        js = w.register_schema("sensor_msgs/msg/JointState", "jsonschema", b'{"type": "object"}')
        bl = w.register_schema("std_msgs/msg/Bool", "jsonschema", b'{"type": "object"}')
        cj = w.register_channel("/joint_states", "json", js)
        cb = w.register_channel("/contact", "json", bl)
        for k, t in enumerate(run.t):
            ns = T0_NS + int(round(t * 1e9))
            msg = {"header": {"stamp": stamp(t), "frame_id": ""}, "name": ["shoulder", "elbow"],
                   "position": [float(v) for v in run.q[k]], "velocity": [float(v) for v in run.qd[k]],
                   "effort": []}
            w.add_message(cj, ns, json.dumps(msg).encode(), ns, sequence=k)
            w.add_message(cb, ns, json.dumps({"data": bool(run.in_contact[k])}).encode(), ns, sequence=k)
        w.finish()


def _cdr_string(s: str, out: bytearray) -> None:
    out += b"\0" * (-len(out) % 4)
    b = s.encode() + b"\0"
    out += struct.pack("<I", len(b)) + b


def _cdr_doubles(v: list[float], out: bytearray) -> None:
    out += b"\0" * (-len(out) % 4)
    out += struct.pack("<I", len(v))
    if v:
        out += b"\0" * (-len(out) % 8)
        out += struct.pack(f"<{len(v)}d", *v)


def joint_state_cdr(ns: int, names: list[str], pos: list[float], vel: list[float], eff: list[float]) -> bytes:
    """A `sensor_msgs/msg/JointState` in little-endian CDR (alignment from
    after the 4-byte encapsulation header, as ROS 2 writes it)."""
    out = bytearray(struct.pack("<iI", ns // 1_000_000_000, ns % 1_000_000_000))
    _cdr_string("", out)
    out += b"\0" * (-len(out) % 4)
    out += struct.pack("<I", len(names))
    for n in names:
        _cdr_string(n, out)
    for v in (pos, vel, eff):
        _cdr_doubles(v, out)
    return b"\0\1\0\0" + bytes(out)


def write_long(path: Path, messages: int, with_effort: bool = False) -> None:
    """`messages` joint states (and as many contact flags) cycling one
    simulated second, stamps running on at 500 Hz, zstd chunks."""
    from mcap.writer import CompressionType
    from mcap.writer import Writer as McapWriter

    run = mujoco_scenes.simulate("edge", duration=1.0, sample_every=4)
    dt = float(run.t[1] - run.t[0])
    n = len(run.t)
    names = ["shoulder", "elbow", "gripper"]
    true_b, false_b = b"\0\1\0\0\1", b"\0\1\0\0\0"
    with open(path, "wb") as f:
        w = McapWriter(f, compression=CompressionType.ZSTD)
        w.start("ros2", "make_log.py")
        js = w.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE.encode())
        bl = w.register_schema("std_msgs/msg/Bool", "ros2msg", BOOL.encode())
        cj = w.register_channel("/joint_states", "cdr", js)
        cb = w.register_channel("/contact", "cdr", bl)
        for k in range(messages):
            i = k % n
            ns = T0_NS + int(round(k * dt * 1e9))
            q = [float(run.q[i, 0]), float(run.q[i, 1]), 0.0]
            qd = [float(run.qd[i, 0]), float(run.qd[i, 1]), 0.0]
            eff = [0.0, 0.0, 0.0] if with_effort else []
            w.add_message(cj, ns, joint_state_cdr(ns, names, q, qd, eff), ns, sequence=k)
            w.add_message(cb, ns, true_b if run.in_contact[i] else false_b, ns, sequence=k)
        w.finish()


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--messages", type=int, help="write a long log of this many joint states")
    ap.add_argument("--out", type=Path, help="the long log's path")
    a = ap.parse_args()
    if a.messages is not None:
        if a.out is None:
            ap.error("--messages needs --out")
        write_long(a.out, a.messages)
        print(f"wrote {a.out}: {a.messages} joint states")
    else:
        (HERE / "arm.urdf").write_text(mujoco_scenes.URDF)
        write(HERE / "arm.mcap")
        print(f"wrote {HERE / 'arm.urdf'} and {HERE / 'arm.mcap'}")
