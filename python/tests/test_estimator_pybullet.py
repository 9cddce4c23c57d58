"""The run-time estimator on a second simulator: the MuJoCo Panda scenes of
``test_estimator`` in PyBullet (``pybullet_panda``: its rigid contact with
a collision margin, a torque-controlled arm), every case of the MuJoCo
table, with the defaults and effort detection, no contact flags."""

from __future__ import annotations

import numpy as np
import pytest
import velcontact as vc
from mujoco_panda import TABLE_CASES, noisy, sustained_metrics
from pybullet_panda import BulletPandaScene

CASES = TABLE_CASES
EVIDENCE = {"velocity": ("velocity",), "torque": ("torque", "support"), "both": ("velocity", "torque", "support")}


@pytest.fixture(scope="module")
def scene(erd) -> BulletPandaScene:
    return BulletPandaScene(erd)


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}")
def test_panda_in_pybullet(scene, case) -> None:
    link, frac = case
    run = scene.simulate_sample(link, frac)
    truth = np.array([lk != "" for lk in run.link])
    # The scene is what it claims: one sustained contact, on the link.
    assert truth.sum() > 1500 and not truth[:300].any()
    assert {lk for lk in run.link if lk} == {link}
    q, qd, tau = noisy(run)
    r = {}
    for name, ev in EVIDENCE.items():
        est = vc.ContactEstimator(scene.model, detect="effort", evidence=ev)
        r[name] = sustained_metrics(scene.model, run, est.run(run.t, q, qd, tau=tau), link)
        print(link, frac, name, {k: r[name][k] for k in ("delay", "right", "median", "p95", "ambiguous", "sure_wrong")})
        assert 0 <= r[name]["delay"] <= 0.01, "effort detection within 10 ms of the impact"
        # Never a confident wrong answer.
        assert r[name]["sure_wrong"] == 0.0, (name, r[name]["sure_wrong"])
    if (link, frac) != ("panda_link6", 0.6):
        # The residual's support isolates the link. At link 6's 0.6 the
        # force passes close to joint 6's axis, so link 5 explains the
        # torques too (83-90% right here, 94-97% in MuJoCo): flagged
        # ambiguous, which the line above holds.
        assert r["torque"]["right"] >= 0.99
        assert r["both"]["right"] >= 0.99
    if link in ("panda_link6", "panda_link7"):
        both = r["both"]
        assert both["median"] <= 0.005 and both["p95"] <= 0.015, both
        assert np.median(both["force_err"]) < 1.0, "force within 1 N"
