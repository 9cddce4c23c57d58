"""Effort detection on PyBullet's logs with the estimator's defaults: a
simulator logs the torque it commands from each sample (applied over the
step after it), and its controller's torque jumps at the start of an
approach and of a retreat. Neither may read as a contact; the contact
must be found within 10 ms of the touch and released within 50 ms of its
end (the estimator's goals), and the estimator must tell how the efforts
were logged."""

from __future__ import annotations

import numpy as np
import pytest
import velcontact as vc

pytest.importorskip("pybullet")
pytest.importorskip("scipy")

from velcontact import scenes  # noqa: E402
from velcontact.scenes.score import score  # noqa: E402

LINK = "panda_link6"


@pytest.fixture(scope="module")
def made(panda, tmp_path_factory) -> dict[str, scenes.Scene]:
    urdf, _ = panda
    out = tmp_path_factory.mktemp("effort")
    paths = scenes.generate(urdf, out, links=[LINK], kinds=["press", "free", "start_in_contact"], conditions=["exact"])
    assert not paths.skipped, paths.skipped
    return {s.kind: s for s in (scenes.load(p) for p in paths)}


def _run(model: vc.RobotModel, sc: scenes.Scene, **options) -> tuple[vc.ContactEstimator, dict]:
    e = vc.ContactEstimator(model, detect="effort", **options)
    return e, e.run(sc.t, sc.q, sc.qd, tau=sc.tau)


def test_a_press_is_found_and_released_with_no_phantom(panda, made) -> None:
    _, model = panda
    sc = made["press"]
    dtau = np.abs(np.diff(sc.tau, axis=0)).max()
    assert dtau > 1.0, f"the log's torque jumps are {dtau} N m"
    _, est = _run(model, sc)
    r = score(est, sc, model=model)
    assert r["false_contacts"] == 0, r
    assert r["detection_delay"] <= 0.01, r
    assert r["release_delay"] <= 0.05, r
    assert r["right_link"] > 0.99, r


def test_free_motion_reports_nothing(panda, made) -> None:
    _, model = panda
    _, est = _run(model, made["free"])
    assert not np.any(est["link"] != ""), "free motion reported a contact"


def test_the_simulators_efforts_read_as_commanded(panda, made) -> None:
    _, model = panda
    e, _ = _run(model, made["press"])
    s, sd = e.effort_timing
    assert s < -0.5 and sd < 0.25, (s, sd)
    fresh = vc.ContactEstimator(model, detect="effort")
    assert fresh.effort_timing[1] == float("inf")


def test_torque_delay_is_an_option(panda, made) -> None:
    _, model = panda
    _, est = _run(model, made["press"], torque_delay=0.003)
    r = score(est, made["press"], model=model)
    assert r["false_contacts"] == 0, r
    with pytest.raises(vc.InvalidInputError, match="torque_delay"):
        vc.ContactEstimator(model, detect="effort", torque_delay=-1.0)


def test_the_default_detection_follows_the_inputs(panda, made) -> None:
    """As the command: flags when given, else the efforts, else an error
    naming ``"always"`` (a contact at every step is never chosen
    silently)."""
    _, model = panda
    sc = made["press"]
    e = vc.ContactEstimator(model)
    assert e.detection == "auto"
    by_default = e.run(sc.t, sc.q, sc.qd, tau=sc.tau)
    assert e.detection == "effort"
    _, effort = _run(model, sc)
    assert list(by_default["link"]) == list(effort["link"])
    flags = np.array([lk != "" for lk in sc.truth_link[:, 0]])
    e = vc.ContactEstimator(model)
    e.run(sc.t, sc.q, sc.qd, tau=sc.tau, in_contact=flags)
    assert e.detection == "flags"
    e.reset()
    assert e.detection == "auto"
    with pytest.raises(vc.InvalidInputError, match="always"):
        vc.ContactEstimator(model).run(sc.t, sc.q, sc.qd)


def test_a_log_that_starts_in_contact_is_not_mirrored_at_lift_off(panda, made) -> None:
    """The calibration takes the contact the log starts in for the model's
    offset; at lift-off that offset goes away, and what is left is no
    contact (it read as one on another link, sure, to the end)."""
    _, model = panda
    sc = made["start_in_contact"]
    e, est = _run(model, sc)
    assert e.started_in_contact
    lift = sc.t[np.nonzero(sc.truth_link[:, 0] != "")[0][-1]]
    late = np.asarray(est["t"]) > lift + 0.05
    assert not np.any(np.asarray(est["link"])[late] != ""), "a contact after the lift-off"
    assert score(est, sc, model=model)["sure_wrong"] == 0.0
