"""The run-time estimator from Python: the API as documented, step by step
against ``run``, and, on example-robot-data's Panda in MuJoCo (its STL
collision meshes, a fixed sphere pressed by one link while the arm moves,
16-bit encoders, 1% torque noise, no contact flags), the link, point and
force against MuJoCo's contact, with velocities only, torques only and
both."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import velcontact as vc
from mujoco_panda import PandaScene, noisy, sustained_metrics

ROOT = Path(__file__).resolve().parents[2]

Q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.9, 0.8, 0.02])


@pytest.fixture(scope="module")
def scene(erd) -> PandaScene:
    return PandaScene(erd)


@pytest.fixture(scope="module")
def link5_run(scene):
    link = "panda_link5"
    s = vc.Surface.from_link(scene.model, link)
    i = int(0.3 * len(s.points))
    run = scene.simulate([(link, s.points[i], s.normals[i])], Q0, push=0.003)
    rng = np.random.default_rng(0)
    q = run.q + rng.normal(size=run.q.shape) * 2 * np.pi / 2**16
    qd = run.qd + rng.normal(size=run.qd.shape) * 1e-3
    tau = run.tau + rng.normal(size=run.tau.shape) * 0.01 * np.abs(run.tau).max(axis=0)
    return run, q, qd, tau


def test_run_keys_and_rows(scene) -> None:
    m = scene.model
    est = vc.ContactEstimator(m, ["panda_link5", "panda_link6"], detect="always", evidence=("velocity",))
    assert est.links == ["panda_link5", "panda_link6"]
    t = np.arange(30) * 1e-3
    q = np.tile(Q0, (30, 1))
    qd = np.tile(np.r_[0.1 * np.ones(7), 0.0], (30, 1))
    out = est.run(t, q, qd)
    assert set(out) == {"step", "t", "link", "point", "point_world", "normal", "force", "std", "probability", "flag"}
    assert len(out["step"]) == 30 and (out["step"] == np.arange(30)).all()
    assert np.isnan(out["force"]).all(), "no torques, no force"
    assert set(out["link"]) <= {"panda_link5", "panda_link6"}

    flags = vc.ContactEstimator(m, ["panda_link5"], evidence=("velocity",))
    ic = np.zeros(30, bool)
    ic[10:20] = True
    out = flags.run(t, q, qd, in_contact=ic)
    no = out["link"] == ""
    assert (out["flag"][no] == "no_contact").all() and np.isnan(out["point"][no]).all()
    assert list(out["flag"][out["step"] == 20]) == ["lost"]


def test_step_equals_run(scene, link5_run) -> None:
    run, q, qd, tau = link5_run
    n = 900
    a = vc.ContactEstimator(scene.model, detect="effort")
    out = a.run(run.t[:n], q[:n], qd[:n], tau=tau[:n])
    b = vc.ContactEstimator(scene.model, detect="effort")
    rows: list[tuple[int, str, str, np.ndarray | None]] = []
    for k in range(n):
        cs = b.step(q[k], qd[k], t=run.t[k], tau=tau[k])
        rows += [(k, c.link, c.flag, c.point) for c in cs] or [(k, "", "no_contact", None)]
    assert [r[0] for r in rows] == list(out["step"])
    assert [r[1] for r in rows] == list(out["link"])
    assert [r[2] for r in rows] == list(out["flag"])
    pts = np.array([r[3] if r[3] is not None else [np.nan] * 3 for r in rows])
    np.testing.assert_array_equal(pts, out["point"])


def test_bad_input_is_named(scene) -> None:
    m = scene.model
    with pytest.raises(vc.InvalidInputError, match="detect"):
        vc.ContactEstimator(m, detect="sometimes")  # type: ignore[arg-type]
    with pytest.raises(vc.InvalidInputError, match="options"):
        vc.ContactEstimator(m, velocity_nosie=0.1)
    with pytest.raises(vc.InvalidInputError, match="evidence"):
        vc.ContactEstimator(m, evidence=("touch",))
    with pytest.raises(vc.InvalidInputError, match="max_contacts"):
        vc.ContactEstimator(m, max_contacts=0)
    est = vc.ContactEstimator(m)
    with pytest.raises(vc.InvalidInputError, match="in_contact"):
        est.step(Q0, np.zeros(8))
    with pytest.raises(vc.ShapeError, match="in_contact"):
        est.step(Q0, np.zeros(8), in_contact=[True, False])


# One press per link, on points whose obstacle is clear of the arm and
# whose MuJoCo contact (on the mesh's convex hull) lies on the mesh.
CASES = [("panda_link3", 0.5), ("panda_link4", 0.7), ("panda_link5", 0.5), ("panda_link6", 0.3), ("panda_link7", 0.3)]
EVIDENCE = {"velocity": ("velocity",), "torque": ("torque", "support"), "both": ("velocity", "torque", "support")}


@pytest.fixture(scope="module")
def presses(scene):
    """Per case and evidence, the metrics of ``sustained_metrics``."""
    out = {}
    for link, frac in CASES:
        run = scene.simulate_sample(link, frac)
        truth = np.array([lk != "" for lk in run.link])
        # The scene is what it claims: one sustained contact, on the link.
        assert truth.sum() > 1500 and not truth[:300].any()
        assert {lk for lk in run.link if lk} == {link}
        q, qd, tau = noisy(run)
        for name, ev in EVIDENCE.items():
            est = vc.ContactEstimator(scene.model, detect="effort", evidence=ev)
            out[link, name] = sustained_metrics(scene.model, run, est.run(run.t, q, qd, tau=tau), link)
    return out


@pytest.mark.parametrize("case", CASES, ids=lambda c: c[0])
def test_panda_in_mujoco(presses, case) -> None:
    link = case[0]
    for name in EVIDENCE:
        r = presses[link, name]
        print(link, name, {k: r[k] for k in ("delay", "right", "median", "p95", "ambiguous", "sure_wrong")})
        assert 0 <= r["delay"] <= 0.01, "effort detection within 10 ms of the impact"
        # Never a confident wrong answer: an estimate not flagged ambiguous
        # is on the right link and within 2 cm.
        assert r["sure_wrong"] == 0.0, (name, r["sure_wrong"])
        # One press is one contact: no second one opens from the torque
        # the first leaves (model error, noise).
        assert r["extra"] == 0.0, (name, r["extra"])
    assert presses[link, "torque"]["right"] >= 0.99, "the residual's support isolates the link"
    assert presses[link, "both"]["right"] >= 0.99
    if link in ("panda_link6", "panda_link7"):
        # Links with six and seven joints below them: the goals hold, and
        # the fusion beats either evidence alone.
        both = presses[link, "both"]
        assert both["median"] <= 0.005 and both["p95"] <= 0.015, both
        assert both["median"] < presses[link, "torque"]["median"]
        assert both["median"] < presses[link, "velocity"]["median"] or presses[link, "velocity"]["right"] < 0.99
        assert np.median(both["force_err"]) < 1.0, "force within 1 N"


@pytest.mark.parametrize("case", [("panda_link6", 0.3, None), ("panda_link7", 0.3, 0.1)], ids=lambda c: c[0])
def test_the_answer_does_not_depend_on_the_sample_spacing(scene, case) -> None:
    """The surface's sample spacing is incidental: at 4 mm and at 10 mm the
    same link, the point within the coarser spacing, never sure and wrong,
    and on link 7 the same share of steps flagged ambiguous (at a fixed
    sliding cost per hop it read 0% at 4 mm and 32% at 10 mm). Link 6's
    share still moves with the spacing (45% and 13%; docs/ESTIMATOR.md)."""
    link, frac, max_flag_change = case
    run = scene.simulate_sample(link, frac)
    q, qd, tau = noisy(run)
    r = {}
    for spacing in (0.004, 0.010):
        est = vc.ContactEstimator(scene.model, detect="effort", spacing=spacing)
        r[spacing] = sustained_metrics(scene.model, run, est.run(run.t, q, qd, tau=tau), link)
        assert r[spacing]["right"] >= 0.99, (spacing, r[spacing]["right"])
        assert r[spacing]["sure_wrong"] == 0.0
        assert r[spacing]["median"] <= 0.006, (spacing, r[spacing]["median"])
    if max_flag_change is not None:
        change = abs(r[0.004]["ambiguous"] - r[0.010]["ambiguous"])
        assert change <= max_flag_change, {s: r[s]["ambiguous"] for s in r}


TWO_CONTACTS = [
    (("panda_link5", 0.5), ("panda_link7", 0.3)),
    (("panda_link4", 0.4), ("panda_link7", 0.3)),
    (("panda_link6", 0.3), ("panda_link7", 0.9)),
]


@pytest.mark.parametrize("pair", TWO_CONTACTS, ids=lambda p: f"{p[0][0][6:]}+{p[1][0][6:]}")
def test_two_contacts_are_reported_and_never_sure(scene, pair) -> None:
    """Presses on two links at once, no flags: a second contact opens from
    the torque the first leaves, so most steps report two, one of them on
    link 7 (whose torque shows on the joints beyond the other link), and
    none is sure: two contacts on seven joints are ten unknowns against
    seven torques, and the arm's motion that keeps both points still has
    one degree of freedom. Reported as one contact, links 6 and 7 read as
    sure and wrong at 9% of the steps."""
    from mujoco_panda import Q0

    targets = []
    for link, frac in pair:
        s = vc.Surface.from_link(scene.model, link)
        i = int(frac * len(s.points))
        targets.append((link, s.points[i], s.normals[i]))
    run = scene.simulate(targets, Q0, push=0.003)
    both = np.array(["+" in lk for lk in run.link])
    assert both.sum() > 1500
    q, qd, tau = noisy(run)
    out = vc.ContactEstimator(scene.model, detect="effort").run(run.t, q, qd, tau=tau)
    onset = int(np.argmax(both))
    steps = np.where(both & (np.arange(len(both)) > onset + 150))[0]
    assert len(steps) > 1000
    live = (out["link"] != "") & (out["flag"] != "lost")
    rows = np.isin(out["step"], steps) & live
    assert (out["flag"][rows] == "ambiguous").all()
    count = np.bincount(out["step"][rows], minlength=len(run.t))[steps]
    assert (count == 2).mean() >= 0.5, (count == 2).mean()
    seven = {"panda_link7", "panda_hand"}
    on_seven = [any(n in seven for n in out["link"][rows & (out["step"] == k)]) for k in steps]
    assert np.mean(on_seven) >= 0.95, np.mean(on_seven)
    if pair == TWO_CONTACTS[0]:
        # One contact at most, as asked: still never sure (the torque
        # it leaves unexplained says so).
        one = vc.ContactEstimator(scene.model, detect="effort", max_contacts=1).run(run.t, q, qd, tau=tau)
        rows = np.isin(one["step"], steps) & (one["link"] != "") & (one["flag"] != "lost")
        assert (np.bincount(one["step"][rows], minlength=len(run.t))[steps] == 1).all()
        assert (one["flag"][rows] == "ambiguous").all()


@pytest.fixture(scope="module")
def binary() -> Path:
    subprocess.run(["cargo", "build", "-q", "-p", "velcontact-cli"], cwd=ROOT, check=True)
    return ROOT / "target" / "debug" / "velcontact"


def test_command_isolates_the_link_from_efforts(scene, binary: Path, tmp_path: Path) -> None:
    """`velcontact localize --link auto` on a ROS 2 log written by the
    third-party writer, with efforts and no contact topic: effort detection
    is chosen and said, the CSV names the touched link, and its rows are
    the Python estimator's on the same data."""
    from mcap_ros2.writer import Writer

    sys.path.insert(0, str(ROOT / "examples" / "arm"))
    import make_log

    run = scene.simulate_sample("panda_link6", 0.3, duration=1.2, retract=1.0)
    q, qd, tau = noisy(run)
    log = tmp_path / "panda.mcap"
    names = scene.model.joint_names
    with open(log, "wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", make_log.JOINT_STATE)
        for k, t in enumerate(run.t):
            w.write_message(
                "/joint_states",
                js,
                {
                    "header": {"stamp": make_log.stamp(t), "frame_id": ""},
                    "name": names,
                    "position": [float(x) for x in q[k]],
                    "velocity": [float(x) for x in qd[k]],
                    "effort": [float(x) for x in tau[k]],
                },
                log_time=make_log.T0_NS + int(round(t * 1e9)),
            )
        w.finish()
    out_csv = tmp_path / "est.csv"
    urdf = scene.erd / "panda_description" / "urdf" / "panda.urdf"
    r = subprocess.run(
        [binary, "localize", log, "--urdf", urdf, "--link", "auto", "--csv", out_csv],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert "detection: effort" in r.stderr and "panda_link6" in r.stderr, r.stderr
    assert "no --contact-topic given; the log has efforts and no std_msgs/msg/Bool topic" in r.stderr, r.stderr
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    # The command counts time from the log's first message, in whole ns.
    ns = np.array([int(round(t * 1e9)) for t in run.t])
    t_log = (ns - ns[0]) * 1e-9
    py = vc.ContactEstimator(scene.model, detect="effort").run(t_log, q, qd, tau=tau)
    assert [row["link"] for row in rows] == list(py["link"])
    assert [row["flag"] for row in rows] == list(py["flag"])
    cli_pts = np.array([[float(row[k]) for k in ("x", "y", "z")] for row in rows])
    np.testing.assert_allclose(cli_pts, py["point"], atol=2e-9)
    truth = np.array([lk != "" for lk in run.link])
    onset = int(np.argmax(truth))
    # The retract fades the force to zero over its last 30 ms: a release
    # as it gets there (0.05 N) is right, so steps under 0.5 N are not
    # sustained contact.
    pressing = np.linalg.norm(np.nan_to_num(run.force[:, 0]), axis=1) > 0.5
    sustained = [row["link"] for row, k in zip(rows, py["step"]) if truth[k] and pressing[k] and k > onset + 150]
    assert sustained and all(lk == "panda_link6" for lk in sustained)

    # Asked for what the log cannot give.
    bundled = ROOT / "examples" / "arm"
    r = subprocess.run(
        [
            binary,
            "localize",
            bundled / "arm.mcap",
            "--urdf",
            bundled / "arm.urdf",
            "--link",
            "auto",
            "--detect",
            "effort",
            "--csv",
            tmp_path / "x.csv",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode != 0 and "effort" in r.stderr, r.stderr
    assert not (tmp_path / "x.csv").exists(), "no half-written output"
    check_foxglove_output(binary, log, urdf, rows, tmp_path)


def check_foxglove_output(binary: Path, log: Path, urdf: Path, rows: list[dict[str, str]], tmp_path: Path) -> None:
    """The estimator's MCAP, read with the third-party ROS 2 and protobuf
    decoders: a point per CSV contact in its link's frame, its force, and
    an arrow of that force whose head is at the point."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory
    from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

    out = tmp_path / "est.mcap"
    r = subprocess.run(
        [binary, "localize", log, "--urdf", urdf, "--link", "auto", "-o", out, "--csv", tmp_path / "again.csv"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    seen: dict[str, list] = {}
    with open(out, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), Ros2DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            seen.setdefault(channel.topic, []).append(msg)
    contacts = [row for row in rows if row["link"]]
    assert len(seen["/velcontact/contact"]) == len(contacts) > 0
    for m, row in zip(seen["/velcontact/contact"], contacts):
        assert m.header.frame_id == row["link"]
        np.testing.assert_allclose([m.point.x, m.point.y, m.point.z], [float(row[k]) for k in "xyz"], atol=1e-9)
    forces = [row for row in contacts if row["fx"] != "nan"]
    assert len(seen["/velcontact/force"]) == len(forces) > 0
    for m, row in zip(seen["/velcontact/force"], forces):
        assert m.header.frame_id == "panda_link0"
        np.testing.assert_allclose(
            [m.vector.x, m.vector.y, m.vector.z], [float(row[k]) for k in ("fx", "fy", "fz")], atol=1e-9
        )
    arrows = [e.arrows[0] for u in seen["/velcontact/scene"] for e in u.entities if e.arrows]
    # No arrow for a force under 1 mN.
    forces = [row for row in forces if np.linalg.norm([float(row[k]) for k in ("fx", "fy", "fz")]) > 1e-3]
    assert len(arrows) == len(forces)
    from scipy.spatial.transform import Rotation

    for a, row in zip(arrows, forces):
        o = a.pose.orientation
        d = Rotation.from_quat([o.x, o.y, o.z, o.w]).apply([1.0, 0.0, 0.0])
        tail = np.array([a.pose.position.x, a.pose.position.y, a.pose.position.z])
        head = tail + d * (a.shaft_length + a.head_length)
        np.testing.assert_allclose(head, [float(row[k]) for k in ("wx", "wy", "wz")], atol=1e-9)
        f = np.array([float(row[k]) for k in ("fx", "fy", "fz")])
        np.testing.assert_allclose(d, f / np.linalg.norm(f), atol=1e-9)
    # Every estimator link's frame at every step, the shapes once.
    steps = len({row["t"] for row in rows})
    assert len(seen["/tf_velcontact"]) % steps == 0 and len(seen["/tf_velcontact"]) >= steps
    shapes = [e for u in seen["/velcontact/scene"] for e in u.entities if e.id.endswith("/surface")]
    assert len({e.id for e in shapes}) == len(shapes) == len(seen["/tf_velcontact"]) // steps
