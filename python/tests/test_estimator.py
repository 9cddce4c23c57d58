"""The run-time estimator from Python: the API as documented, step by step
against ``run``, and, on example-robot-data's Panda in MuJoCo (its STL
collision meshes, a fixed sphere pressed by one link while the arm moves,
16-bit encoders, 1% torque noise, no contact flags), the link, point and
force against MuJoCo's contact, with velocities only, torques only and
both."""

from __future__ import annotations

import numpy as np
import pytest
import velcontact as vc
from mujoco_panda import PandaScene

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


def evaluate(run, out, link):
    truth = np.array([lk != "" for lk in run.link])
    onset = int(np.argmax(truth))
    step = out["step"]
    detected = step[np.argmax(out["link"] != "")]
    sustained = truth & (np.arange(len(truth)) > onset + 150)
    rows = np.array([np.where(step == k)[0][0] for k in np.where(sustained)[0]])
    right = out["link"][rows] == link
    err = np.linalg.norm(out["point"][rows] - run.point[sustained, 0], axis=1)
    return {
        "delay_s": (detected - onset) * 1e-3,
        "right": right.mean(),
        "median_mm": np.median(err[right]) * 1e3,
        "flags": out["flag"][rows],
        "err": err,
        "right_rows": right,
        "force_err": np.linalg.norm(out["force"][rows] - run.force[sustained, 0], axis=1),
    }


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
    est = vc.ContactEstimator(m)
    with pytest.raises(vc.InvalidInputError, match="in_contact"):
        est.step(Q0, np.zeros(8))
    with pytest.raises(vc.ShapeError, match="in_contact"):
        est.step(Q0, np.zeros(8), in_contact=[True, False])


@pytest.mark.parametrize("evidence", [("velocity",), ("torque", "support"), ("velocity", "torque", "support")])
def test_panda_in_mujoco_never_confidently_wrong(scene, link5_run, evidence) -> None:
    run, q, qd, tau = link5_run
    est = vc.ContactEstimator(scene.model, detect="effort", evidence=evidence)
    r = evaluate(run, est.run(run.t, q, qd, tau=tau), "panda_link5")
    print(evidence, {k: v for k, v in r.items() if k in ("delay_s", "right", "median_mm")})
    assert 0 <= r["delay_s"] <= 0.01, "effort detection within 10 ms of the impact"
    # An estimate that is not flagged ambiguous is on the right link and
    # within 2 cm: never a confident wrong answer.
    sure = r["flags"] != "ambiguous"
    assert (r["right_rows"][sure]).all()
    assert (r["err"][sure] < 0.02).all(), np.sort(r["err"][sure])[-5:]
    if "torque" in evidence:
        assert r["right"] >= 0.99, "the residual's support isolates the link"
    if evidence == ("velocity", "torque", "support"):
        pressed = run.force[~np.isnan(run.force[:, 0, 0]), 0]
        assert np.median(r["force_err"]) < 0.25 * np.median(np.linalg.norm(pressed, axis=1))
