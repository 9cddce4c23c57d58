"""The scene generator's truth against the robot's dynamics, and the
scorer against hand-made estimates of known error.

Scenes here are generated in PyBullet from example-robot-data's Panda (a
URDF with meshes, fingers and a mimic joint): the truth is checked against
velcontact's dynamics (itself checked against Pinocchio in
``test_pinocchio.py``) and its collision surface; the scorer's figures are
checked on estimates built from that truth with errors put in by hand."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import velcontact as vc
from velcontact import scenes
from velcontact.scenes.generator import touchable_links
from velcontact.scenes.plan import DT, joints_of

pytest.importorskip("pybullet")
pytest.importorskip("scipy")

LINK = "panda_link5"


@pytest.fixture(scope="module")
def files(panda, tmp_path_factory) -> dict[str, Path]:
    """A slide (press, then slide with friction), a tap and free motion on
    the Panda, exact, with model error and on a soft obstacle: each
    scene's ``.npz``."""
    urdf, _ = panda
    out = tmp_path_factory.mktemp("scenes")
    paths = scenes.generate(
        urdf, out, links=[LINK], kinds=["slide", "tap", "free"], conditions=["exact", "model", "soft"]
    )
    assert not paths.skipped, paths.skipped
    return {f"{s.kind}/{s.condition.name}": p for p, s in ((p, scenes.load(p)) for p in paths)}


@pytest.fixture(scope="module")
def made(files) -> dict[str, scenes.Scene]:
    """The scenes of ``files``, loaded back."""
    return {k: scenes.load(p) for k, p in files.items()}


def _residual(model: vc.RobotModel, sc: scenes.Scene) -> tuple[np.ndarray, np.ndarray]:
    """``tau_logged - rnea(q, qd, qdd)`` (the simulated semi-implicit step's
    acceleration) and ``J_c^T f`` of the truth, per step (T-1, nv)."""
    q, qd, tau = sc.q_true[:-1], sc.qd[:-1], sc.tau[:-1]
    qdd = np.diff(sc.qd, axis=0) / DT
    res = np.array([model.rnea(q[i], qd[i], qdd[i]) for i in range(len(q))]) - tau
    jtf = np.zeros_like(res)
    for k in range(sc.truth_link.shape[1]):
        for i in np.where(sc.truth_link[:-1, k] != "")[0]:
            lk = str(sc.truth_link[i, k])
            J = model.point_jacobian(lk, sc.truth_point[i, k], q[i], frame="world")
            jtf[i] += J.T @ sc.truth_force[i, k]
    return res, jtf


def test_truth_is_the_dynamics_residual(panda, made) -> None:
    """With no model error and exact sensors, the logged effort minus the
    model's torque is ``J_c^T f`` of the truth within 1% of its size, at
    every contact step from 10 ms after a touch begins (the impact's first
    steps, while PyBullet's solver settles, are off by up to 0.12 N m at
    0.5-4 N), within 0.2% over the whole contact; in free motion it is
    zero (within 5 mN m for 10 ms after a lift-off). On the arm's joints: the fingers are two servoed joints in the
    simulator, whose mimic coupling (the model's one finger coordinate)
    gives way by up to 0.7 N for the millisecond of a tap's impact."""
    urdf, model = panda
    arm = joints_of(model, urdf.read_text()).movable
    assert arm.sum() == 7
    for key in ("slide/exact", "tap/exact", "free/exact", "slide/soft", "tap/soft"):
        _check_residual(model, arm, key, made[key])


def _check_residual(model: vc.RobotModel, arm: np.ndarray, key: str, sc: scenes.Scene) -> None:
    """The checks of :func:`test_truth_is_the_dynamics_residual` on one scene."""
    res, jtf = _residual(model, sc)
    res, jtf = res[:, arm], jtf[:, arm]
    touch = sc.in_contact[:-1]
    if key.startswith("tap/"):
        assert 80 <= touch.sum() < 200, (key, touch.sum())  # a tap: under 200 ms
    elif key.startswith("slide/"):
        assert touch.sum() > 1500, (key, touch.sum())
    size = np.linalg.norm(jtf, axis=1)
    err = np.linalg.norm(res - jtf, axis=1)
    settled = touch & (np.convolve(touch, np.ones(10), "full")[: len(touch)] >= 10)
    worst = float(np.max(err[settled] - 0.01 * size[settled], initial=0.0))
    assert worst <= 5e-3, (key, worst)  # N m: at lift-off the force itself goes to zero
    if touch.any():
        assert err[touch].sum() <= 0.002 * size[touch].sum(), (key, err[touch].sum() / size[touch].sum())
    # Free steps: zero, but for the 10 ms after a lift-off (a soft
    # contact's last pull as it parts, a few mN m, which PyBullet reports
    # as no contact).
    ended = np.r_[False, touch[:-1]] & ~touch
    after = (np.convolve(ended, np.ones(10), "full")[: len(touch)] > 0) & ~touch
    assert np.all(err[~touch & ~after] <= 1e-3), (key, float(err[~touch & ~after].max()))
    assert np.all(err[after] <= 5e-3), (key, float(err[after].max(initial=0.0)))


@pytest.fixture(scope="module")
def in_mujoco(panda, tmp_path_factory) -> dict[str, scenes.Scene]:
    """The slide and tap of ``files``, and a held push, played in MuJoCo
    under the same conditions (so the same attempts are kept)."""
    pytest.importorskip("mujoco")
    urdf, _ = panda
    out = tmp_path_factory.mktemp("mujoco")
    paths = scenes.generate(
        urdf, out, links=[LINK], kinds=["slide", "tap", "push_held"], conditions=["exact", "model", "soft"],
        simulator="mujoco", mcap=False,
    )
    assert not paths.skipped, paths.skipped
    return {f"{s.kind}/{s.condition.name}": s for s in map(scenes.load, paths)}


def test_mujoco_truth_is_the_dynamics_residual(panda, in_mujoco) -> None:
    """MuJoCo's scenes meet the residual checks of PyBullet's: its contact
    forces (``mj_contactForce``, signed onto the link) at its points are
    what the logged effort leaves over the model's torque, and free
    steps leave nothing."""
    urdf, model = panda
    arm = joints_of(model, urdf.read_text()).movable
    for key in ("slide/exact", "tap/exact", "push_held/exact", "slide/soft"):
        sc = in_mujoco[key]
        assert sc.simulator == "mujoco" and sc.name.endswith("__mujoco"), sc.name
        _check_residual(model, arm, key, sc)
    soft, rigid = in_mujoco["slide/soft"], in_mujoco["slide/exact"]
    k = scenes.CONDITIONS["soft"].contact_stiffness
    assert k is not None
    # MuJoCo's rigid contact holds within 0.3 mm; the soft one sinks about f/k.
    assert rigid.notes["depth_m"] <= 3e-4 and 0.5 * 10.0 / k <= soft.notes["depth_m"] <= 3.0 * 10.0 / k


def test_two_simulators_agree(panda, made, in_mujoco) -> None:
    """The same script in PyBullet and MuJoCo (planned alike, played in
    each): the contact holds over the same steps, at the same point of the
    link within 2 mm in median, and at the same force within 10%; the two
    contact models differ (friction 0.25 effective in PyBullet, 0.5 in
    MuJoCo), so this is the tolerance of a truth, not of a copy."""
    _, model = panda
    for key in ("slide/exact", "tap/exact"):
        a, b = made[key], in_mujoco[key]
        assert a.notes["attempt"] == b.notes["attempt"], key  # the same pose and point
        ta, tb = a.truth_link[:, 0] != "", b.truth_link[:, 0] != ""
        # PyBullet collides a mesh 1 mm out (its margin): a tap's 0.11 m/s
        # approach touches 9 ms sooner there.
        assert abs(int(ta.sum()) - int(tb.sum())) <= max(0.05 * ta.sum(), 15), (key, ta.sum(), tb.sum())
        both = ta & tb
        d = np.linalg.norm(a.truth_point[both, 0] - b.truth_point[both, 0], axis=1)
        assert np.median(d) <= 2e-3, (key, float(np.median(d)))
        fa = np.median(np.linalg.norm(a.truth_force[both, 0], axis=1))
        fb = np.median(np.linalg.norm(b.truth_force[both, 0], axis=1))
        assert abs(fa - fb) <= 0.1 * fa, (key, fa, fb)


def test_a_soft_obstacle_gives_way(made) -> None:
    """On the ``soft`` condition's obstacle (5 kN/m) a press sinks about
    ``f / k`` into the link's surface, and the impact's force peak is gone;
    on a rigid one it sinks by less than 0.3 mm."""
    k = scenes.CONDITIONS["soft"].contact_stiffness
    assert k is not None
    for kind in ("slide", "tap"):
        soft, rigid = made[f"{kind}/soft"], made[f"{kind}/exact"]
        f = np.linalg.norm(soft.truth_force[:, 0], axis=1)
        level = float(np.nanmedian(f))
        assert 0.5 * level / k <= soft.notes["depth_m"] <= 1.5 * np.nanmax(f) / k, (kind, soft.notes["depth_m"])
        assert rigid.notes["depth_m"] <= 3e-4, (kind, rigid.notes["depth_m"])
        peak = np.nanmax(np.linalg.norm(rigid.truth_force[:, 0], axis=1))
        assert np.nanmax(f) < 0.5 * peak, (kind, np.nanmax(f), peak)


def test_model_error_is_in_the_simulation(panda, made) -> None:
    """With model error (masses, COMs, a payload, joint friction) the free
    motion's residual against the URDF's model is far from zero: the
    estimator is given a model that is off."""
    _, model = panda
    res, _ = _residual(model, made["free/model"])
    assert np.median(np.abs(res).max(axis=1)) > 0.5  # N m


def test_truth_points_lie_on_the_collision_surface(panda, made) -> None:
    """Every contact point is within 0.5 mm of the link's collision hull
    (what the simulator collides)."""
    from scipy.spatial import ConvexHull

    _, model = panda
    sc = made["slide/exact"]
    for lk in set(sc.truth_link[sc.truth_link != ""].tolist()):
        s = vc.Surface.from_link(model, lk, spacing=0.002)
        pts, el = np.asarray(s.points), np.asarray(s.elements)
        sel = sc.truth_link[:, 0] == lk
        p = sc.truth_point[sel, 0]
        best = np.full(len(p), np.inf)
        for e in np.unique(el):
            hull = ConvexHull(pts[el == e])
            d = p @ hull.equations[:, :3].T + hull.equations[:, 3]
            best = np.minimum(best, np.abs(d.max(axis=1)))
        assert best.max() <= 5e-4, (lk, float(best.max()))
        n = sc.truth_normal[sel, 0]
        assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-6)


def test_friction_opposes_the_slip(panda, made) -> None:
    """In the slide the tangential force on the link opposes the contact
    point's tangential velocity, within the friction cone."""
    _, model = panda
    sc = made["slide/exact"]
    checked = 0
    for i in np.where(sc.truth_link[:, 0] == LINK)[0]:
        q, qd = sc.q_true[i], sc.qd[i]
        h = model.link_pose(LINK, q)
        n = h[:3, :3] @ sc.truth_normal[i, 0]
        v = model.point_jacobian(LINK, sc.truth_point[i, 0], q, frame="world") @ qd
        vt = v - (v @ n) * n
        f = sc.truth_force[i, 0]
        ft = f - (f @ n) * n
        assert f @ n < 0  # pushes into the link, against its outward normal
        if np.linalg.norm(vt) > 2e-3 and np.linalg.norm(ft) > 0.05:
            checked += 1
            assert ft @ vt < 0, (i, ft, vt)
            assert np.linalg.norm(ft) <= 1.01 * abs(f @ n)
    assert checked > 200


def test_generation_is_deterministic(panda, made, tmp_path) -> None:
    urdf, _ = panda
    again = scenes.load(scenes.generate(urdf, tmp_path, links=[LINK], kinds=["tap"], conditions=["exact"])[0])
    first = made["tap/exact"]
    for name in ("q", "qd", "tau", "truth_point", "truth_force"):
        np.testing.assert_array_equal(getattr(again, name), getattr(first, name), err_msg=name)
    assert (again.truth_link == first.truth_link).all()


def test_mcap_holds_the_log_and_the_truth(files, made) -> None:
    """The MCAP is a robot's log: every simulated joint by name with
    positions, velocities and efforts; the truth on its own topics."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    sc = made["tap/exact"]
    npz = files["tap/exact"]
    topics: dict[str, int] = {}
    names: list[str] = []
    with open(npz.with_suffix(".mcap"), "rb") as f:
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if channel.topic == "/joint_states" and not names:
                names = list(msg.name)
                assert len(msg.effort) == len(msg.name) == len(msg.velocity) == len(msg.position)
    assert topics["/joint_states"] == len(sc.t)
    assert topics["/truth/in_contact"] == len(sc.t)
    assert topics["/truth/contact_0/point"] == int((sc.truth_link[:, 0] != "").sum())
    assert set(sc.joint_names) <= set(names)


# ---------------------------------------------------------------- scorer


def _truth_rows(sc: scenes.Scene, model: vc.RobotModel, shift=None, flag="tracked", link=None, lag=0.0):
    """An estimate that reports the truth (slot 0) at each contact step:
    moved by ``shift`` (m, world, at the true pose), under another link's
    name, flagged, or starting ``lag`` s late."""
    t, lk, pt, fl, fo = [], [], [], [], []
    start = None
    for i in range(len(sc.t)):
        name = str(sc.truth_link[i, 0])
        if not name:
            start = None
            continue
        start = sc.t[i] if start is None else start
        if sc.t[i] < start + lag - 1e-9:
            continue
        p = sc.truth_point[i, 0].copy()
        use = name
        if shift is not None:
            h = model.link_pose(name, sc.q_true[i])
            p = p + h[:3, :3].T @ shift
        if link is not None:
            use = link
            h0, h1 = model.link_pose(name, sc.q_true[i]), model.link_pose(link, sc.q_true[i])
            pw = h0[:3, :3] @ sc.truth_point[i, 0] + h0[:3, 3]
            p = h1[:3, :3].T @ (pw - h1[:3, 3])  # the same world point, named on another link
        t.append(sc.t[i])
        lk.append(use)
        pt.append(p)
        fl.append(flag)
        fo.append(sc.truth_force[i, 0])
    return {"t": np.array(t), "link": lk, "point": np.array(pt), "flag": fl, "force": np.array(fo)}


def test_score_of_the_truth_is_perfect(panda, made) -> None:
    _, model = panda
    sc = made["slide/exact"]
    r = scenes.score(_truth_rows(sc, model), sc, model=model)
    assert r["right_link"] == 1.0 and r["missed"] == 0.0
    assert r["median_mm"] < 1e-6 and r["p95_mm"] < 1e-6
    assert r["sure_wrong"] == 0.0 and r["ambiguous"] == 0.0
    assert r["detection_delay"] == 0.0 and r["release_delay"] == 0.0
    assert r["force_error"] < 1e-9
    assert r["false_contacts"] == 0 and r["free_seconds"] > 0.5


def test_score_measures_an_offset(panda, made) -> None:
    """1 cm off: the right link, 10 mm, not wrong; 5 cm off and sure:
    every step sure and wrong; the same flagged ambiguous: none."""
    _, model = panda
    sc = made["slide/exact"]
    r = scenes.score(_truth_rows(sc, model, shift=np.array([0.01, 0, 0])), sc, model=model)
    assert r["right_link"] == 1.0
    assert r["median_mm"] == pytest.approx(10.0, abs=1e-6) and r["p95_mm"] == pytest.approx(10.0, abs=1e-6)
    assert r["sure_wrong"] == 0.0
    far = _truth_rows(sc, model, shift=np.array([0, 0.05, 0]))
    r = scenes.score(far, sc, model=model)
    assert r["sure_wrong"] == 1.0 and r["median_mm"] == pytest.approx(50.0, abs=1e-6)
    far["flag"] = ["ambiguous"] * len(far["flag"])
    r = scenes.score(far, sc, model=model)
    assert r["sure_wrong"] == 0.0 and r["ambiguous"] == 1.0


def test_score_counts_another_link_as_wrong(panda, made) -> None:
    _, model = panda
    sc = made["slide/exact"]
    r = scenes.score(_truth_rows(sc, model, link="panda_link2"), sc, model=model)
    assert r["right_link"] == 0.0 and r["sure_wrong"] == 1.0 and math.isnan(r["median_mm"])
    assert r["missed"] == 0.0  # reported, on the wrong link


def test_score_measures_delays_and_phantoms(panda, made) -> None:
    """Reports 30 ms late: a 30 ms detection delay; a report held 0.2 s
    past lift-off: a 200 ms release delay; a report in free motion: a
    false contact per its minutes of free time."""
    _, model = panda
    sc = made["tap/exact"]
    r = scenes.score(_truth_rows(sc, model, lag=0.03), sc, model=model)
    assert r["detection_delay"] == pytest.approx(0.03, abs=1.5 * DT)
    force = np.linalg.norm(np.nan_to_num(sc.truth_force[:, 0]), axis=1)
    touch = int(np.where(sc.truth_link[:, 0] != "")[0][0])
    level = int(np.where(force >= 0.9 * sc.force_level)[0][0])
    assert 0 <= level - touch < 30  # a tap reaches its level at the impact
    assert r["detection_delay_at_level"] == pytest.approx(0.03 - (level - touch) * DT, abs=1.5 * DT)
    assert scenes.score(_truth_rows(sc, model), sc, model=model)["detection_delay_at_level"] == 0.0
    est = _truth_rows(sc, model)
    last = float(est["t"][-1])
    extra = np.arange(1, 201) * DT + last
    est2 = {
        "t": np.r_[est["t"], extra],
        "link": est["link"] + [LINK] * 200,
        "point": np.r_[est["point"], np.repeat(est["point"][-1:], 200, axis=0)],
        "flag": est["flag"] + ["tracked"] * 200,
        "force": np.r_[est["force"], np.repeat(est["force"][-1:], 200, axis=0)],
    }
    r = scenes.score(est2, sc, model=model)
    assert r["release_delay"] == pytest.approx(0.2 + DT, abs=1.5 * DT)
    free = made["free/exact"]
    phantom = {"t": free.t[1000:1100], "link": [LINK] * 100, "point": np.zeros((100, 3)), "flag": ["tracked"] * 100}
    r = scenes.score(phantom, free, model=model)
    assert r["false_contacts"] == 1
    assert r["false_per_minute"] == pytest.approx(60.0 / r["free_seconds"])
    assert r["sure_wrong"] == 1.0
    r = scenes.score({"t": [], "link": [], "point": np.zeros((0, 3))}, free, model=model)
    assert r["false_contacts"] == 0 and r["sure_wrong"] == 0.0


def test_score_reads_csv_and_parquet_alike(panda, made, tmp_path) -> None:
    """The command's CSV (x, y, z, fx, fy, fz columns, absolute stamps) and
    a Parquet file score as the dict does."""
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    _, model = panda
    sc = made["slide/exact"]
    est = _truth_rows(sc, model, shift=np.array([0, 0, 0.004]))
    want = scenes.score(est, sc, model=model)
    path = tmp_path / "est.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "link", "flag", "x", "y", "z", "fx", "fy", "fz"])
        for i in range(len(est["t"])):
            w.writerow([repr(float(est["t"][i]) + sc.t0_ns * 1e-9), est["link"][i], est["flag"][i],
                        *(repr(float(x)) for x in est["point"][i]), *(repr(float(x)) for x in est["force"][i])])
    got = scenes.score(path, sc, model=model)
    pq.write_table(pa.table({"t": est["t"], "link": est["link"], "flag": est["flag"], "x": est["point"][:, 0],
                             "y": est["point"][:, 1], "z": est["point"][:, 2]}), tmp_path / "est.parquet")
    got_pq = scenes.score(tmp_path / "est.parquet", sc, model=model)
    for k in ("right_link", "median_mm", "p95_mm", "sure_wrong", "missed", "detection_delay", "release_delay"):
        assert got[k] == pytest.approx(want[k], abs=1e-6), k
        assert got_pq[k] == pytest.approx(want[k], abs=1e-6), k
    assert got["force_error"] == pytest.approx(want["force_error"], abs=1e-6)


def test_score_rejects_bad_estimates(panda, made, tmp_path) -> None:
    _, model = panda
    sc = made["tap/exact"]
    with pytest.raises(FileNotFoundError, match="no such estimate"):
        scenes.score(tmp_path / "missing.csv", sc, model=model)
    (tmp_path / "bad.csv").write_text("time,where\n1,2\n")
    with pytest.raises(ValueError, match="bad.csv: no 't' column"):
        scenes.score(tmp_path / "bad.csv", sc, model=model)


def test_generate_rejects_bad_arguments(panda, tmp_path) -> None:
    urdf, model = panda
    assert LINK in touchable_links(model)
    with pytest.raises(ValueError, match="link 'nope' cannot be touched"):
        scenes.generate(urdf, tmp_path, links=["nope"])
    with pytest.raises(ValueError, match="unknown scene kind 'poke'"):
        scenes.generate(urdf, tmp_path, links=[LINK], kinds=["poke"])
    with pytest.raises(ValueError, match="unknown condition 'wet'"):
        scenes.generate(urdf, tmp_path, links=[LINK], conditions=["wet"])
    with pytest.raises(ValueError, match="simulator 'gazebo'"):
        scenes.generate(urdf, tmp_path, simulator="gazebo")


def test_commands_generate_localize_and_score(panda, files, tmp_path, capsys) -> None:
    """``velcontact localize --csv`` on a scene's MCAP, then ``velcontact
    score`` on its CSV: the figures as JSON, the same as the Python call's;
    a missing file is exit code 1 with its name, a bad argument 2."""
    import json

    from velcontact.cli import main

    urdf, model = panda
    npz = files["tap/exact"]
    est = tmp_path / "est.csv"
    assert main(["localize", str(npz.with_suffix(".mcap")), "--urdf", str(urdf), "--link", "auto",
                 "--csv", str(est)]) == 0
    capsys.readouterr()
    assert main(["score", str(est), str(npz), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    want = scenes.score(est, scenes.load(npz), model=model)
    assert got["scene"] == want["scene"] and got["sustained_steps"] == want["sustained_steps"]
    for k in ("right_link", "sure_wrong", "missed"):
        assert got[k] == pytest.approx(want[k]), k
    assert isinstance(got["misses"], list)
    assert main(["score", str(tmp_path / "none.csv"), str(npz)]) == 1
    assert "none.csv: no such estimate file" in capsys.readouterr().err
    assert main(["score", str(npz.with_suffix(".mcap")), str(npz)]) == 1
    assert "an MCAP file" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["scenes", str(urdf)])
    assert e.value.code == 2
    assert main(["scenes", str(tmp_path / "no.urdf"), str(tmp_path)]) == 1
    assert "no.urdf: no such URDF file" in capsys.readouterr().err


def test_a_bounce_is_not_a_release(panda, made) -> None:
    """A 10 ms gap in the truth's touch (a bounce), reported through: no
    lift-off, no second onset, no false contact."""
    import dataclasses

    _, model = panda
    sc = made["slide/exact"]
    est = _truth_rows(sc, model)
    i0 = int(np.where(sc.truth_link[:, 0] != "")[0][0]) + 500
    link = sc.truth_link.copy()
    link[i0 : i0 + 10, 0] = ""
    bounced = dataclasses.replace(sc, truth_link=link)
    r = scenes.score(est, bounced, model=model)
    assert len(r["detection_delays"]) == 1 and r["detection_delay"] == 0.0
    assert len(r["release_delays"]) == 1 and r["release_delay"] == 0.0
    assert r["false_contacts"] == 0 and r["sure_wrong"] == 0.0


@pytest.mark.parametrize("shape", ["edge", "face", "cylinder"])
def test_every_obstacle_shape_touches(panda, shape, tmp_path) -> None:
    """Each contact mode makes a press whose contact holds (a box's edge
    across the link, a box's face against it, a cylinder's side), in a
    right-handed obstacle frame."""
    from velcontact.scenes.plan import Target, obstacle_for

    urdf, model = panda
    ob = obstacle_for(model, Target(LINK, np.zeros(3), np.array([0.0, 0.0, 1.0])), np.zeros(model.nq), shape, 0.005,
                      np.random.default_rng(0))
    assert np.linalg.det(ob.axes) == pytest.approx(1.0)
    made = scenes.generate(urdf, tmp_path, links=[LINK], kinds=["press"], shapes=[shape], conditions=["exact"],
                           mcap=False)
    assert not made.skipped, made.skipped
    sc = scenes.load(made[0])
    assert sc.shape == shape and (sc.truth_link[:, 0] == LINK).sum() > 1500


def _planned(press: np.ndarray, window: tuple[float, float]):
    """A one-target script of ``len(press)`` steps with that press force
    and planned span, and its ideal simulation: in contact over the span
    at the press's force."""
    from velcontact.scenes.simulate import Raw, Script

    n = len(press)
    t = np.arange(n) * DT
    touch = (t >= window[0]) & (t <= window[1])
    link = np.where(touch, LINK, "").astype(object)[:, None]
    force = np.zeros((n, 1, 3))
    force[:, 0, 2] = np.where(touch, press, 0.0)
    z = np.zeros((n, 1))
    script = Script(z, z, [], [], press[:, None], windows=[window])
    raw = Raw(["j"], z, z, z, link, np.zeros((n, 1, 3)), np.zeros((n, 1, 3)), force)
    return script, raw


def test_a_jammed_or_stray_contact_is_refused() -> None:
    """The generator keeps a simulation only if it is the scene planned:
    contact within the planned span (plus a margin for the approach) and a
    press at its planned force, not a link jammed into an obstacle its
    path runs through."""
    from velcontact.scenes.generator import STRAY_MARGIN, STRAY_TIME, fault

    n = 3000
    press = np.where((np.arange(n) * DT >= 0.6) & (np.arange(n) * DT <= 2.4), 5.0, 0.0)
    script, raw = _planned(press, (0.6, 2.4))
    assert fault(raw, script) is None
    # Touching within the margin is the approach; beyond it is a stray.
    early = raw.truth_link.copy()
    a = int(round((0.6 - STRAY_MARGIN) / DT))
    early[a : a + 100, 0] = LINK
    raw.truth_link = early
    assert fault(raw, script) is None
    late = early.copy()
    b = int(round((2.4 + STRAY_MARGIN + 0.01) / DT))
    late[b : b + int(round(2 * STRAY_TIME / DT)), 0] = LINK
    raw.truth_link = late
    assert "outside the planned span" in (fault(raw, script) or "")
    # A link pushed into the obstacle at 16 times the planned force.
    script, raw = _planned(press, (0.6, 2.4))
    raw.truth_force *= 16.0
    assert "off the planned 5.0 N" in (fault(raw, script) or "")
    # A jam at the end of the span (a fifth of it) is a fault too.
    script, raw = _planned(press, (0.6, 2.4))
    raw.truth_force[2000:2400] *= 16.0
    assert "at 22% of the span" in (fault(raw, script) or "")
    script, raw = _planned(press, (0.6, 2.4))
    raw.truth_force *= 0.4
    assert fault(raw, script) is not None


BOX_URDF = """<robot name="box"><link name="base"/>
<link name="box"><inertial><mass value="1"/>
<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
<collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
<joint name="j" type="revolute"><parent link="base"/><child link="box"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="10" velocity="1"/></joint></robot>"""


def test_a_tilt_lands_a_cube_face_at_45_degrees(tmp_path) -> None:
    """Pivoting a cube on the middle of an edge (its normal the bisector
    of the two faces) lands either face after a quarter of a right angle
    turned the other way: 45 degrees, within the surface's sampling."""
    from velcontact.scenes.plan import Target, tilt_angle

    urdf = tmp_path / "box.urdf"
    urdf.write_text(BOX_URDF)
    model = vc.RobotModel.from_urdf(urdf)
    n = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    tg = Target("box", np.array([0.05, 0.0, 0.05]), n, np.array([0.0, 1.0, 0.0]))
    angle, sign = tilt_angle(model, tg)
    assert angle == pytest.approx(np.pi / 4, abs=0.05) and sign in (1.0, -1.0)
    with pytest.raises(ValueError, match="needs a target on an edge"):
        tilt_angle(model, Target("box", tg.point, n))


def test_edge_on_edge_and_a_tilt(panda, tmp_path) -> None:
    """``crossed`` presses a box's edge on one of the link's edges (the
    truth on the link's edge samples); ``tilt`` pivots a link edge on a
    face until the face beside it lands: the contact's normal in the link
    frame turns by the planned landing angle within one contact."""
    urdf, model = panda
    link = "panda_hand"
    made = scenes.generate(urdf, tmp_path, links=[link], kinds=["press", "tilt"], shapes=["crossed"],
                           conditions=["exact"], mcap=False)
    assert not made.skipped, made.skipped
    by = {s.kind: s for s in map(scenes.load, made)}
    assert by["press"].shape == "crossed" and by["tilt"].shape == "face"
    s = vc.Surface.from_link(model, link)
    edges = np.asarray(s.points)[np.asarray(s.kinds) == 1]
    sc = by["press"]
    on = sc.truth_link[:, 0] == link
    d = [np.min(np.linalg.norm(edges - p, axis=1)) for p in sc.truth_point[on, 0][::25]]
    assert on.sum() > 1500 and np.median(d) <= 3e-3, (on.sum(), float(np.median(d)))
    sc = by["tilt"]
    on = sc.truth_link[:, 0] == link
    a, b = int(sc.notes["tilt_start"] / DT), int(sc.notes["tilt_end"] / DT)
    assert on[a - 50 : b + 50].all()
    n = sc.truth_normal[:, 0]
    turned = float(np.arccos(np.clip(n[a - 50] @ n[b + 50], -1.0, 1.0)))
    planned = float(sc.notes["tilt_rad"])
    assert 0.05 <= planned <= 0.8 and abs(turned - planned) <= max(0.5 * planned, np.radians(3)), (turned, planned)
    f = np.linalg.norm(sc.truth_force[on, 0], axis=1)
    assert 8.0 <= np.median(f) <= 12.0


def test_a_link_without_an_inertial_is_massless_in_both_simulators(tmp_path) -> None:
    """A URDF link with no ``<inertial>`` has no mass (as the model reads
    it); PyBullet alone would give it 1 kg and a unit inertia, an error the
    estimator would be scored against (the xArm 7's ``link_eef``)."""
    from velcontact.scenes.simulate import World
    from velcontact.scenes.simulate_mujoco import MujocoWorld

    urdf = tmp_path / "tipped.urdf"
    urdf.write_text(BOX_URDF.replace(
        "</robot>",
        '<link name="tip"/><joint name="t" type="fixed"><parent link="box"/><child link="tip"/>'
        '<origin xyz="0 0 0.2"/></joint></robot>',
    ))
    model = vc.RobotModel.from_urdf(urdf)
    w = World(model, urdf, None, np.random.default_rng(0))
    try:
        assert w.pb.getDynamicsInfo(w.robot, w.link_index["tip"], physicsClientId=w.c)[0] == 0.0
    finally:
        w.close()
    pytest.importorskip("mujoco")
    assert MujocoWorld(model, urdf, None, np.random.default_rng(0)).mm.body("tip").mass[0] == 0.0
