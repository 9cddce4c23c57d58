"""The run-time estimator on a second simulator: the MuJoCo Panda scenes of
``test_estimator`` in PyBullet (``pybullet_panda``: its rigid contact with
a collision margin, a torque-controlled arm), every case of the MuJoCo
table, with the defaults and effort detection, no contact flags."""

from __future__ import annotations

import numpy as np
import pytest
import velcontact as vc
from mujoco_panda import TABLE_CASES, noisy, stepwise_metrics, sustained_metrics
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
        # One press is one contact.
        assert r[name]["extra"] == 0.0, (name, r[name]["extra"])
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


SLIDES = [("panda_link4", 0.4), ("panda_link5", 0.5), ("panda_link6", 0.3), ("panda_link7", 0.3)]


@pytest.mark.parametrize("case", SLIDES, ids=lambda c: f"{c[0]}-{c[1]}")
def test_a_sliding_contact_in_pybullet(scene, case) -> None:
    """After the press, only the point's normal velocity is held: the link
    slides and rolls over the sphere, and on links 6 and 7 the contact
    crosses onto the next link (link 6's onto link 5 and 7, link 7's onto
    link 6 and the hand). Sure and wrong only for as long as the evidence
    takes to see a crossing (25 ms); a contact missed only while too light
    to detect (2 N) or at its impact (5 ms)."""
    link, frac = case
    run = scene.simulate_sample(link, frac, slide=True)
    q, qd, tau = noisy(run)
    out = vc.ContactEstimator(scene.model, detect="effort").run(run.t, q, qd, tau=tau)
    r = stepwise_metrics(scene.model, run, out)
    print(link, frac, {k: r[k] for k in ("steps", "links", "right", "median", "ambiguous", "missed", "sure_wrong")})
    assert r["steps"] > 1000 and link in r["links"]
    # The steps at which the touched link changes, or a contact starts.
    changes = [k for k in range(1, len(run.link)) if run.link[k] and run.link[k] != run.link[k - 1]]
    for k in r["sure_wrong_steps"]:
        assert any(0 <= k - c <= 25 for c in changes), f"sure and wrong at step {k}, {run.link[k]}"
    force = np.linalg.norm(np.nan_to_num(run.force[:, 0]), axis=1)
    reported = {int(s) for s, n, f in zip(out["step"], out["link"], out["flag"]) if n and f != "lost"}
    for k in range(len(run.link)):
        if run.link[k] and k not in reported and force[k] > 2.0:
            assert any(0 <= k - c <= 5 for c in changes), f"missed {force[k]:.1f} N at step {k}"
