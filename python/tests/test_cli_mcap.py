"""The real `velcontact` binary on a log written by the real ROS 2 MCAP
writer (`mcap-ros2-support`), its outputs read back by the real readers."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples" / "arm"))
import make_log  # noqa: E402


@pytest.fixture(scope="module")
def binary() -> Path:
    subprocess.run(["cargo", "build", "-q", "-p", "velcontact-cli"], cwd=ROOT, check=True)
    return ROOT / "target" / "debug" / "velcontact"


@pytest.mark.parametrize(
    ("with_velocity", "compression"), [(True, "zstd"), (False, "zstd"), (True, "lz4"), (True, "none")]
)
def test_localize_a_ros2_log(binary: Path, tmp_path: Path, with_velocity: bool, compression: str) -> None:
    log = tmp_path / "arm.mcap"
    make_log.write(log, duration=0.8, with_velocity=with_velocity, compression=compression)
    (tmp_path / "arm.urdf").write_text(make_log.mujoco_scenes.URDF)
    out_csv, out_mcap = tmp_path / "est.csv", tmp_path / "est.mcap"
    r = subprocess.run(
        [binary, "localize", log, "--urdf", tmp_path / "arm.urdf", "--link", "fore",
         "--contact-topic", "/contact", "--csv", out_csv, "-o", out_mcap],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr
    truth = {m.log_time_ns: m.ros_msg.point for m in read_ros2_messages(log, topics=["/ground_truth/contact"])}
    est = {m.log_time_ns: m.ros_msg for m in read_ros2_messages(out_mcap, topics=["/velcontact/fore/contact"])}
    with open(out_mcap, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    assert {c.topic for c in summary.channels.values()} == {
        "/velcontact/fore/contact", "/velcontact/fore/candidates", "/velcontact/fore/scene", "/tf_velcontact"}
    common = sorted(set(truth) & set(est))
    assert len(common) > 0.9 * len(truth)
    assert all(est[k].header.frame_id == "fore" for k in common)
    err = np.array([np.hypot(est[k].point.x - truth[k].x, est[k].point.y - truth[k].y) for k in common])
    # Velocities from the log, or by finite differences of the positions.
    assert np.median(err) < (1e-5 if with_velocity else 1e-3), np.median(err)
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 400
    inside = [r for r in rows if r["in_contact"] == "1"]
    assert sum(r["x"] != "nan" for r in inside) > 0.9 * len(inside)
    assert all(r["x"] == "nan" for r in rows if r["in_contact"] == "0")


def test_foxglove_outputs_open_with_the_protobuf_reader(binary: Path, tmp_path: Path) -> None:
    from mcap_protobuf.decoder import DecoderFactory
    from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

    out = tmp_path / "est.mcap"
    r = subprocess.run(
        [binary, "localize", ROOT / "examples/arm/arm.mcap", "--urdf", ROOT / "examples/arm/arm.urdf",
         "--link", "fore", "--contact-topic", "/contact", "--csv", tmp_path / "est.csv", "-o", out],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr
    seen: dict[str, list] = {}
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), Ros2DecoderFactory()])
        for schema, channel, _, msg in reader.iter_decoded_messages():
            seen.setdefault(channel.topic, []).append((schema.name if schema else "", msg))
    assert {s for s, _ in seen["/velcontact/fore/candidates"]} == {"foxglove.PointCloud"}
    assert {s for s, _ in seen["/velcontact/fore/scene"]} == {"foxglove.SceneUpdate"}
    assert {s for s, _ in seen["/tf_velcontact"]} == {"foxglove.FrameTransform"}
    first_scene = seen["/velcontact/fore/scene"][0][1]
    surface = [e for e in first_scene.entities if e.id == "fore/surface"][0]
    assert (surface.cubes[0].size.x, surface.cubes[0].size.y) == pytest.approx((0.2, 0.02))
    cloud = seen["/velcontact/fore/candidates"][-1][1]
    assert [f.name for f in cloud.fields] == ["x", "y", "z", "normal_velocity"] and cloud.point_stride == 16
    pts = np.frombuffer(cloud.data, dtype="<f4").reshape(-1, 4)
    assert cloud.frame_id == "fore" and len(pts) > 0 and np.all(np.abs(pts[:, 0] - 0.1) <= 0.1 + 1e-6)
    assert np.all(np.isfinite(pts[:, 3]))  # colour by it in Foxglove (0 on the exact zero set)
    tf = seen["/tf_velcontact"][0][1]
    assert tf.parent_frame_id == "base" and tf.child_frame_id == "fore"
    # The estimate sphere follows the PointStamped estimate.
    est = [m for _, m in seen["/velcontact/fore/contact"]]
    spheres = [
        e.spheres[0].pose.position
        for _, u in seen["/velcontact/fore/scene"]
        for e in u.entities
        if e.id == "fore/estimate"
    ]
    assert len(spheres) == len(est)
    assert spheres[-1].x == pytest.approx(est[-1].point.x)


ODOMETRY = """std_msgs/Header header
string child_frame_id
geometry_msgs/PoseWithCovariance pose
geometry_msgs/TwistWithCovariance twist
""" + make_log.HEADER + """================================================================================
MSG: geometry_msgs/PoseWithCovariance
Pose pose
float64[36] covariance
================================================================================
MSG: geometry_msgs/Pose
Point position
Quaternion orientation
""" + make_log.POINT + """================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
================================================================================
MSG: geometry_msgs/TwistWithCovariance
Twist twist
float64[36] covariance
================================================================================
MSG: geometry_msgs/Twist
Vector3 linear
Vector3 angular
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""


def test_floating_base_from_odometry_with_the_particle_filter(binary: Path, tmp_path: Path) -> None:
    """The Fig. 10 cylinder as a floating base: its state from
    `nav_msgs/msg/Odometry` (twist in the child frame), joint states that
    carry no joint of the model, and `--filter particle`."""
    from mcap_ros2.writer import Writer

    sys.path.insert(0, str(ROOT / "python" / "tests"))
    import mujoco_fig10

    fall = mujoco_fig10.simulate(yaw_deg=0.0, spin=3.0)
    (tmp_path / "cyl.urdf").write_text(mujoco_fig10.URDF)
    log = tmp_path / "fall.mcap"
    with open(log, "wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", make_log.JOINT_STATE)
        od = w.register_msgdef("nav_msgs/msg/Odometry", ODOMETRY)
        bl = w.register_msgdef("std_msgs/msg/Bool", make_log.BOOL)
        for k, t in enumerate(fall.t):
            ns = make_log.T0_NS + int(round(t * 1e9))
            header = {"stamp": make_log.stamp(t), "frame_id": "world"}
            p, tw = fall.base_pose[k], fall.base_twist[k]
            w.write_message("/odom", od, {
                "header": header, "child_frame_id": "cylinder",
                "pose": {"pose": {"position": dict(zip("xyz", map(float, p[:3]))),
                                  "orientation": dict(zip("xyzw", map(float, p[3:])))},
                         "covariance": [0.0] * 36},
                "twist": {"twist": {"linear": dict(zip("xyz", map(float, tw[:3]))),
                                    "angular": dict(zip("xyz", map(float, tw[3:])))},
                          "covariance": [0.0] * 36},
            }, log_time=ns)
            w.write_message("/joint_states", js, {"header": header, "name": ["fan"], "position": [0.0],
                                                  "velocity": [0.0], "effort": []}, log_time=ns)
            w.write_message("/contact", bl, {"data": bool(fall.in_contact[k])}, log_time=ns)
        w.finish()
    out_csv = tmp_path / "est.csv"
    r = subprocess.run(
        [binary, "localize", log, "--urdf", tmp_path / "cyl.urdf", "--link", "cylinder", "--floating-base",
         "--base-odom-topic", "/odom", "--contact-topic", "/contact", "--filter", "particle", "--csv", out_csv],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(fall.t)
    world = np.array([[float(r["wx"]), float(r["wy"]), float(r["wz"])] for r in rows])
    k0 = int(np.argmax(fall.in_contact))
    k50 = int(np.searchsorted(fall.t, fall.t[k0] + 0.05 - 1e-9))
    assert np.linalg.norm(world[k50] - fall.contact_world[k50]) < 5e-3
    assert np.isnan(world[:k0]).all()


def test_json_encoded_messages(binary: Path, tmp_path: Path) -> None:
    log = tmp_path / "json.mcap"
    make_log.write_json(log)
    (tmp_path / "arm.urdf").write_text(make_log.mujoco_scenes.URDF)
    cdr = tmp_path / "cdr.mcap"
    make_log.write(cdr, duration=0.5)
    out = {}
    for name, path in [("json", log), ("cdr", cdr)]:
        r = subprocess.run([binary, "localize", path, "--urdf", tmp_path / "arm.urdf", "--link", "fore",
                            "--contact-topic", "/contact"], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        out[name] = r.stdout.splitlines()
    # JSON and CDR give the same rows (the JSON log has no extra joint).
    assert len(out["json"]) == len(out["cdr"]) > 100
    assert out["json"] == out["cdr"]


def test_cli_and_python_defaults_give_one_answer(binary: Path, tmp_path: Path) -> None:
    """`velcontact localize` with its defaults and the Python defaults
    (`VelocityLocalizer(Surface.from_link(...)).localize_series`) give the
    same estimates, posteriors and flags on the bundled log."""
    import velcontact as vc

    log = ROOT / "examples" / "arm" / "arm.mcap"
    urdf = ROOT / "examples" / "arm" / "arm.urdf"
    out_csv = tmp_path / "est.csv"
    r = subprocess.run(
        [binary, "localize", log, "--urdf", urdf, "--link", "fore", "--contact-topic", "/contact", "--csv", out_csv],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr
    assert "contact tracker" in r.stderr and "planar" in r.stderr, r.stderr
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    # The same joint states and flags, read with the Python readers: header
    # stamps, velocities from the log, the contact flag in force at each.
    model = vc.RobotModel.from_urdf(str(urdf))
    msgs = [m.ros_msg for m in read_ros2_messages(log, topics=["/joint_states"])]
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs])
    idx = [list(msgs[0].name).index(j) for j in model.joint_names]
    q = np.array([[m.position[i] for i in idx] for m in msgs])
    qd = np.array([[m.velocity[i] for i in idx] for m in msgs])
    contact = sorted(
        (
            m.ros_msg.header.stamp.sec * 10**9 + m.ros_msg.header.stamp.nanosec
            if hasattr(m.ros_msg, "header")
            else m.log_time_ns,
            m.ros_msg.data,
        )
        for m in read_ros2_messages(log, topics=["/contact"])
    )
    cs = np.array([c[0] for c in contact])
    cv = np.array([c[1] for c in contact])
    k = np.searchsorted(cs, stamps, side="right")
    in_contact = np.where(k > 0, cv[np.maximum(k - 1, 0)], False)
    t = (stamps - stamps[0]) * 1e-9
    loc = vc.VelocityLocalizer(vc.Surface.from_link(model, "fore", spacing=0.002))
    est, _, flags, alt = loc.localize_series(
        model.link_twists("fore", q, qd), in_contact, t=t, return_flags=True, return_alternatives=True
    )
    assert len(rows) == len(est)
    got = np.array([[float(r["x"]), float(r["y"]), float(r["z"])] for r in rows])
    assert [r["in_contact"] == "1" for r in rows] == list(in_contact)
    assert in_contact.sum() > 100
    np.testing.assert_allclose(got, est, atol=1e-8, equal_nan=True)
    assert [r["flag"] for r in rows] == list(flags)
    p = np.array([float(r["p"]) for r in rows])
    np.testing.assert_allclose(p, alt["probability"], atol=1e-8, equal_nan=True)


def box_stl(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> str:
    """An ASCII STL of the box [lo, hi] (12 triangles, outward normals)."""
    corners = np.array([[(lo, hi)[i >> k & 1][k] for k in range(3)] for i in range(8)])
    quads = [(0, 2, 6, 4), (1, 5, 7, 3), (0, 4, 5, 1), (2, 3, 7, 6), (0, 1, 3, 2), (4, 6, 7, 5)]
    out = ["solid box"]
    for a, b, c, d in quads:
        for tri in ((a, b, c), (a, c, d)):
            p = corners[list(tri)]
            n = np.cross(p[1] - p[0], p[2] - p[0])
            n /= np.linalg.norm(n)
            if n @ (p.mean(axis=0) - corners.mean(axis=0)) < 0:
                p = p[::-1]
                n = -n
            out.append(f"facet normal {n[0]} {n[1]} {n[2]}\nouter loop")
            out += [f"vertex {v[0]} {v[1]} {v[2]}" for v in p]
            out.append("endloop\nendfacet")
    return "\n".join(out + ["endsolid box"]) + "\n"


def test_a_mesh_link_is_drawn_as_one_triangle_list(binary: Path, tmp_path: Path) -> None:
    from mcap_protobuf.decoder import DecoderFactory

    (tmp_path / "fore.stl").write_text(box_stl((0.0, -0.01, -0.01), (0.2, 0.01, 0.01)))
    urdf = (ROOT / "examples/arm/arm.urdf").read_text().replace(
        '<geometry><box size="0.2 0.02 0.02"/></geometry>',
        f'<geometry><mesh filename="{tmp_path / "fore.stl"}"/></geometry>', 1)
    (tmp_path / "arm.urdf").write_text(urdf.replace('<origin xyz="0.1 0 0"/><geometry><mesh', "<geometry><mesh", 1))
    out = tmp_path / "est.mcap"
    r = subprocess.run(
        [binary, "localize", ROOT / "examples/arm/arm.mcap", "--urdf", tmp_path / "arm.urdf",
         "--link", "fore", "--contact-topic", "/contact", "--csv", tmp_path / "est.csv", "-o", out],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        scenes = [m for _, _, _, m in reader.iter_decoded_messages(topics=["/velcontact/fore/scene"])]
    surface = [e for u in scenes for e in u.entities if e.id == "fore/surface"]
    assert len(surface) == 1, "the link's shape is sent once"
    (tri,) = surface[0].triangles
    assert not surface[0].spheres
    assert len(tri.indices) == 36 and len(tri.points) == 8  # 12 triangles over the box's 8 corners
    p = np.array([[v.x, v.y, v.z] for v in tri.points])
    np.testing.assert_allclose(p.min(axis=0), [0.0, -0.01, -0.01], atol=1e-9)
    np.testing.assert_allclose(p.max(axis=0), [0.2, 0.01, 0.01], atol=1e-9)

