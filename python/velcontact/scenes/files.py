"""A scene's two files: ``NAME.npz`` (numpy arrays, what :func:`load`
reads) and ``NAME.mcap`` (a ROS 2 log, what ``velcontact localize`` and
ROS tools read). Each is written to a temporary file and renamed, so a
scene on disk is whole or absent.

The MCAP holds ``/joint_states`` (``sensor_msgs/msg/JointState``: every
simulated movable joint by name, positions, velocities and efforts, header
stamps from ``t0_ns``), and the truth on topics of its own:
``/truth/in_contact`` (``std_msgs/msg/Bool``, every step), and per slot
``K`` while it touches: ``/truth/contact_K/point``
(``geometry_msgs/msg/PointStamped``, in the frame of the touched link,
which ``header.frame_id`` names), ``/truth/contact_K/normal``
(``geometry_msgs/msg/Vector3Stamped``, the link's outward normal, link
frame) and ``/truth/contact_K/force`` (``Vector3Stamped``, the force on
the link, frame ``world``, N). A metadata record ``velcontact_scene``
describes the scene (its ``.npz`` keys other than arrays, as JSON)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from .spec import Condition, Scene

T0_NS = 1_700_000_000_000_000_000

_HEADER = """================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
JOINT_STATE = (
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n" + _HEADER
)
BOOL = "bool data\n"
POINT_STAMPED = (
    "std_msgs/Header header\ngeometry_msgs/Point point\n"
    + _HEADER
    + "================================================================================\n"
    "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
)
VECTOR3_STAMPED = (
    "std_msgs/Header header\ngeometry_msgs/Vector3 vector\n"
    + _HEADER
    + "================================================================================\n"
    "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
)

_META = (
    "urdf",
    "robot",
    "kind",
    "link",
    "shape",
    "seed",
    "force_level",
    "moving_object",
    "simulator",
    "t0_ns",
    "notes",
)


def _describe(scene: Scene) -> dict[str, Any]:
    d = {k: getattr(scene, k) for k in _META}
    d["condition"] = scene.condition.to_dict()
    d["joint_names"] = list(scene.joint_names)
    return d


def _replace(tmp: Path, final: Path) -> None:
    os.replace(tmp, final)


def save(scene: Scene, out_dir: Path, log: dict[str, Any] | None = None) -> Path:
    """Writes ``NAME.npz`` and, with ``log`` (``names`` and the
    simulated joints' ``q``, ``qd``, ``tau``), ``NAME.mcap``; returns the
    ``.npz`` path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    npz = out_dir / f"{scene.name}.npz"
    tmp = out_dir / f".{scene.name}.npz.tmp"
    arrays = {
        k: getattr(scene, k)
        for k in ("t", "q", "qd", "tau", "q_true", "truth_point", "truth_normal", "truth_force")
    }
    arrays["truth_link"] = np.asarray(scene.truth_link, dtype=str)
    if log is not None:
        arrays["log_names"] = np.asarray(log["names"], dtype=str)
        for k in ("q", "qd", "tau"):
            arrays[f"log_{k}"] = log[k]
    with open(tmp, "wb") as f:
        np.savez_compressed(f, meta=np.array(json.dumps(_describe(scene))), **arrays)
    _replace(tmp, npz)
    if log is not None:
        write_mcap(scene, log, out_dir / f"{scene.name}.mcap")
    return npz


def load(path: str | os.PathLike[str]) -> Scene:
    """A scene from its ``.npz`` (or its ``.mcap``: the ``.npz`` beside it)."""
    p = Path(path)
    if p.suffix == ".mcap":
        p = p.with_suffix(".npz")
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such scene file")
    with np.load(p, allow_pickle=False) as z:
        try:
            meta = json.loads(str(z["meta"]))
        except KeyError:
            raise ValueError(f"{p}: not a velcontact scene (no 'meta' array)") from None
        a = {k: z[k] for k in z.files if k != "meta"}
    link = a["truth_link"].astype(object)
    return Scene(
        urdf=meta["urdf"],
        robot=meta["robot"],
        kind=meta["kind"],
        link=meta["link"],
        shape=meta["shape"],
        condition=Condition.from_dict(meta["condition"]),
        seed=int(meta["seed"]),
        force_level=float(meta["force_level"]),
        t=a["t"],
        joint_names=list(meta["joint_names"]),
        q=a["q"],
        qd=a["qd"],
        tau=a["tau"],
        q_true=a["q_true"],
        truth_link=link,
        truth_point=a["truth_point"],
        truth_normal=a["truth_normal"],
        truth_force=a["truth_force"],
        moving_object=bool(meta["moving_object"]),
        simulator=str(meta.get("simulator", "pybullet")),  # scenes written before MuJoCo: PyBullet's
        t0_ns=int(meta["t0_ns"]),
        notes=meta.get("notes", {}),
    )


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _vec(v: np.ndarray) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def write_mcap(scene: Scene, log: dict[str, Any], path: Path) -> None:
    """The scene's ROS 2 MCAP (see the module doc)."""
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer

    tmp = path.with_name(f".{path.name}.tmp")
    names = [str(n) for n in log["names"]]
    with open(tmp, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        bl = w.register_msgdef("std_msgs/msg/Bool", BOOL)
        ps = w.register_msgdef("geometry_msgs/msg/PointStamped", POINT_STAMPED)
        vs = w.register_msgdef("geometry_msgs/msg/Vector3Stamped", VECTOR3_STAMPED)
        w.add_metadata("velcontact_scene", {"scene": json.dumps(_describe(scene))})
        touching = scene.in_contact
        for k, t in enumerate(scene.t):
            ns = scene.t0_ns + int(round(float(t) * 1e9))
            hdr = {"stamp": _stamp(ns), "frame_id": ""}
            msg = {
                "header": hdr,
                "name": names,
                "position": [float(x) for x in log["q"][k]],
                "velocity": [float(x) for x in log["qd"][k]],
                "effort": [float(x) for x in log["tau"][k]],
            }
            w.write_message("/joint_states", js, msg, log_time=ns, publish_time=ns, sequence=k)
            w.write_message("/truth/in_contact", bl, {"data": bool(touching[k])}, log_time=ns, publish_time=ns)
            for slot in range(scene.truth_link.shape[1]):
                link = scene.truth_link[k, slot]
                if not link:
                    continue
                top = f"/truth/contact_{slot}"
                lh = {"stamp": _stamp(ns), "frame_id": str(link)}
                w.write_message(
                    f"{top}/point", ps, {"header": lh, "point": _vec(scene.truth_point[k, slot])}, log_time=ns
                )
                w.write_message(
                    f"{top}/normal", vs, {"header": lh, "vector": _vec(scene.truth_normal[k, slot])}, log_time=ns
                )
                wh = {"stamp": _stamp(ns), "frame_id": "world"}
                w.write_message(
                    f"{top}/force", vs, {"header": wh, "vector": _vec(scene.truth_force[k, slot])}, log_time=ns
                )
        w.finish()
    _replace(tmp, path)
