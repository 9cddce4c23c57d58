"""The URDF as the simulator gets it: collision geometry only, every mesh
resolved as the command resolves it (``RobotModel.resolve_mesh``: package
folders, ROS paths, the URDF's own package), and, under a condition with
model error, the robot changed from the one the estimator is given."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._velcontact import RobotModel
from .spec import ModelError

PAYLOAD_LINK = "velcontact_payload"


@dataclass
class SimUrdf:
    """The simulator's URDF text, the flange the payload hangs from, and
    each joint's mimic (leader, multiplier, offset)."""

    text: str
    flange: str | None
    mimic: dict[str, tuple[str, float, float]]


def _floats(s: str | None, n: int) -> np.ndarray:
    if s is None:
        return np.zeros(n)
    v = np.array([float(x) for x in s.split()])
    if v.shape != (n,):
        raise ValueError(f"expected {n} numbers, got {s!r}")
    return v


def flange_link(root: ET.Element) -> str | None:
    """The child of the last revolute (or continuous) joint along the
    longest chain of such joints from the root: where a tool or payload
    hangs on an arm."""
    joints = root.findall("joint")
    children: dict[str, list[ET.Element]] = {}
    child_of = set()
    for j in joints:
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None:
            continue
        children.setdefault(p.get("link", ""), []).append(j)
        child_of.add(c.get("link", ""))
    roots = [lk.get("name", "") for lk in root.findall("link") if lk.get("name") not in child_of]
    best: tuple[int, str | None] = (0, None)

    def walk(link: str, depth: int) -> None:
        nonlocal best
        for j in children.get(link, []):
            c = j.find("child")
            assert c is not None
            child = c.get("link", "")
            d = depth + (j.get("type") in ("revolute", "continuous") and j.find("mimic") is None)
            if d > best[0]:
                best = (d, child)
            walk(child, d)

    for r in roots:
        walk(r, 0)
    return best[1]


def simulator_urdf(
    model: RobotModel, urdf_path: Path, model_error: ModelError | None, rng: np.random.Generator
) -> SimUrdf:
    """The URDF for the simulator (see the module doc). With
    ``model_error`` every link with an inertial gets its mass scaled and
    its centre of mass moved (the inertia tensor scaled with the mass),
    and a fixed link of the payload's mass hangs from the flange."""
    root = ET.fromstring(urdf_path.read_text())
    mimic: dict[str, tuple[str, float, float]] = {}
    for j in root.findall("joint"):
        m = j.find("mimic")
        if m is not None:
            mimic[j.get("name", "")] = (
                m.get("joint", ""),
                float(m.get("multiplier", "1")),
                float(m.get("offset", "0")),
            )
    for link in root.findall("link"):
        name = link.get("name", "")
        for v in link.findall("visual"):
            link.remove(v)
        if link.find("inertial") is None:
            # A link without an inertial has no mass in the URDF (and in the
            # model); PyBullet would give it 1 kg and a unit inertia (the
            # xArm 7's link_eef: 1.2-5.9 N m of residual in free motion).
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "mass", value="0")
            ET.SubElement(inertial, "inertia", ixx="0", iyy="0", izz="0", ixy="0", ixz="0", iyz="0")
        for c in link.findall("collision"):
            for mesh in c.iter("mesh"):
                fn = mesh.get("filename")
                if fn is None:
                    raise ValueError(f"{urdf_path}: link {name!r}: a <mesh> without filename")
                path = Path(model.resolve_mesh(name, fn))
                if path.suffix.lower() not in (".stl", ".obj"):
                    raise ValueError(
                        f"{urdf_path}: link {name!r}: mesh {fn} is {path.suffix}; PyBullet's collision "
                        "shapes read STL and OBJ"
                    )
                mesh.set("filename", str(path))
        if model_error is None:
            continue
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_el = inertial.find("mass")
        if mass_el is None:
            continue
        s = 1.0 + rng.uniform(-model_error.mass, model_error.mass)
        mass_el.set("value", repr(float(mass_el.get("value", "0")) * s))
        it = inertial.find("inertia")
        if it is not None:
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                if it.get(k) is not None:
                    it.set(k, repr(float(it.get(k, "0")) * s))
        origin = inertial.find("origin")
        if origin is None:
            origin = ET.SubElement(inertial, "origin")
        d = rng.normal(size=3)
        d *= model_error.com * rng.uniform() ** (1 / 3) / max(float(np.linalg.norm(d)), 1e-12)
        origin.set("xyz", " ".join(repr(float(x)) for x in _floats(origin.get("xyz"), 3) + d))
    flange = flange_link(root)
    if model_error is not None and model_error.payload > 0 and flange is not None:
        pl = ET.SubElement(root, "link", name=PAYLOAD_LINK)
        inertial = ET.SubElement(pl, "inertial")
        ET.SubElement(inertial, "mass", value=repr(model_error.payload))
        # A 6 cm cube's inertia.
        i = model_error.payload * 0.06**2 / 6
        ET.SubElement(inertial, "inertia", ixx=repr(i), iyy=repr(i), izz=repr(i), ixy="0", ixz="0", iyz="0")
        j = ET.SubElement(root, "joint", name=PAYLOAD_LINK + "_joint", type="fixed")
        ET.SubElement(j, "parent", link=flange)
        ET.SubElement(j, "child", link=PAYLOAD_LINK)
        ET.SubElement(j, "origin", xyz=f"0 0 {model_error.payload_offset!r}")
    return SimUrdf(ET.tostring(root, encoding="unicode"), flange, mimic)
