"""Writes the fuzz targets' seed corpus from the project's own files: the
first 40 messages of the bundled log re-written with zstd, lz4 and no
compression, and unchunked; a JointState, Bool, Odometry, PoseStamped and
TwistStamped payload in CDR and JSON; the bundled and fixture URDFs; and a
small STL, OBJ and COLLADA box. Run from the repository root:

    .venv/bin/python fuzz/make_corpus.py
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "fuzz" / "corpus"



def write_copy(path: Path, summary, msgs, **writer_options) -> None:
    """Writes `msgs` with the schemas and channels of `summary` to `path`,
    the `Writer` taking `writer_options` (compression, chunking)."""
    with open(path, "wb") as f:
        w = Writer(f, **writer_options)
        w.start(profile="ros2", library="velcontact corpus")
        ids = {}
        for sid, s in summary.schemas.items():
            ids[("s", sid)] = w.register_schema(s.name, s.encoding, s.data)
        for cid, c in summary.channels.items():
            ids[("c", cid)] = w.register_channel(c.topic, c.message_encoding, ids[("s", c.schema_id)])
        for _, channel, m in msgs:
            w.add_message(ids[("c", channel.id)], m.log_time, m.data, m.publish_time, m.sequence)
        w.finish()


def logs() -> tuple[list, list[str]]:
    d = OUT / "mcap_scan"
    d.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "examples" / "arm" / "arm.mcap", d / "arm.mcap")
    with open(ROOT / "examples" / "arm" / "arm.mcap", "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        msgs = []
        for schema, channel, message in r.iter_messages():
            msgs.append((schema, channel, message))
            if len(msgs) >= 40:
                break
    for label, comp, chunk in [
        ("zstd", CompressionType.ZSTD, 1 << 20),
        ("lz4", CompressionType.LZ4, 1 << 20),
        ("none", CompressionType.NONE, 1 << 20),
        ("small_chunks", CompressionType.ZSTD, 256),
    ]:
        write_copy(d / f"arm40_{label}.mcap", summary, msgs, compression=comp, chunk_size=chunk)
    write_copy(d / "arm40_unchunked.mcap", summary, msgs, use_chunking=False)
    return [m for _, _, m in msgs], [c.topic for _, c, _ in msgs]


def payloads(messages, topics) -> None:
    d = OUT / "payloads"
    d.mkdir(parents=True, exist_ok=True)
    # The first byte picks the role (byte % 5) and JSON (bit 7).
    roles = {"/joint_states": 0, "/contact": 1}
    seen = set()
    for m, t in zip(messages, topics):
        if t in roles and t not in seen:
            seen.add(t)
            (d / f"cdr_{t.strip('/')}").write_bytes(bytes([roles[t]]) + m.data)
    stamp = {"sec": 1, "nanosec": 5}
    pose = {"position": {"x": 1, "y": 2, "z": 3}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}
    twist = {"linear": {"x": 0.1, "y": 0, "z": 0}, "angular": {"x": 0, "y": 0, "z": 0.2}}
    js = {"header": {"stamp": stamp}, "name": ["a", "b"], "position": [0.1, 0.2], "velocity": [0.0, 1.0]}
    for pick, obj, label in [
        (0, js, "joint"),
        (1, {"data": True}, "bool"),
        (2, {"header": {"stamp": stamp}, "pose": {"pose": pose}, "twist": {"twist": twist}}, "odom"),
        (3, {"header": {"stamp": stamp}, "pose": pose}, "pose"),
        (4, {"header": {"stamp": stamp}, "twist": twist}, "twist"),
    ]:
        (d / f"json_{label}").write_bytes(bytes([0x80 | pick]) + json.dumps(obj).encode())


def urdfs() -> None:
    d = OUT / "urdf"
    d.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "examples" / "arm" / "arm.urdf", d / "arm.urdf")
    for p in (ROOT / "tests" / "fixtures").glob("*.urdf"):
        if p.stat().st_size < 20000:
            shutil.copy(p, d / p.name)


def meshes() -> None:
    d = OUT / "mesh"
    d.mkdir(parents=True, exist_ok=True)
    v = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
    tris = [(0, 2, 1), (1, 2, 3), (4, 5, 6), (5, 7, 6), (0, 1, 4), (1, 5, 4),
            (2, 6, 3), (3, 6, 7), (0, 4, 2), (2, 4, 6), (1, 3, 5), (3, 7, 5)]
    stl = "solid box\n" + "".join(
        "facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {' '.join(map(str, v[i]))}\n" for i in t)
        + "endloop\nendfacet\n" for t in tris) + "endsolid box\n"
    (d / "box_stl").write_bytes(b"\x00" + stl.encode())
    obj = "".join(f"v {' '.join(map(str, p))}\n" for p in v) + "".join(
        f"f {t[0] + 1} {t[1] + 1} {t[2] + 1}\n" for t in tris)
    (d / "box_obj").write_bytes(b"\x01" + obj.encode())
    pos = " ".join(" ".join(map(str, p)) for p in v)
    idx = " ".join(" ".join(map(str, t)) for t in tris)
    dae = f"""<?xml version="1.0"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
<library_geometries><geometry id="g"><mesh>
<source id="p"><float_array id="pa" count="24">{pos}</float_array>
<technique_common><accessor source="#pa" count="8" stride="3"><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
<vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
<triangles count="12"><input semantic="VERTEX" source="#v" offset="0"/><p>{idx}</p></triangles>
</mesh></geometry></library_geometries>
<library_visual_scenes><visual_scene id="s"><node><instance_geometry url="#g"/></node></visual_scene></library_visual_scenes>
<scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""
    (d / "box_dae").write_bytes(b"\x02" + dae.encode())


if __name__ == "__main__":
    msgs, topics = logs()
    payloads(msgs, topics)
    urdfs()
    meshes()
    for p in sorted(OUT.rglob("*")):
        if p.is_file():
            print(p.relative_to(ROOT), p.stat().st_size)
