"""The default localizer on data from a second simulator (PyBullet) and on
robot descriptions as they ship: answers that must not change with
parameters that should not matter (sample spacing, flag timing, URDF
rounding), and sample counts that mean what they say."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet_scenes as ps
import pytest
import velcontact as vc

pybullet_data = pytest.importorskip("pybullet_data")

SPACINGS = [0.0005, 0.001, 0.002, 0.003, 0.005, 0.01]


@pytest.fixture(scope="module")
def leg() -> vc.RobotModel:
    return vc.RobotModel.from_urdf_string(ps.urdf())


@pytest.fixture(scope="module", params=ps.KINDS)
def scene(request, tmp_path_factory) -> ps.Scene:
    return ps.scene(request.param, tmp=tmp_path_factory.mktemp("pb"))


# The goals on the median error over sustained contact: a hard contact, and
# the minitaur's soft one (its zero set trails the contact by the
# compression rate over the link's turning rate).
MEDIAN_GOAL = {"cylinder": 0.5e-3, "wall_edge": 0.5e-3, "minitaur": 3e-3}


def test_the_scene_slides_along_the_link(scene) -> None:
    run = scene.run
    sus = ps.sustained(run)
    assert sus.sum() > 1000
    along = run.contact_link[sus, 0 if scene.kind != "minitaur" else 2]
    lo, hi = {"minitaur": (0.05, 0.16)}.get(scene.kind, (0.115, 0.29))
    assert along.min() < lo and along.max() > hi, "the contact slides along the link"


def test_same_answer_at_every_spacing(scene) -> None:
    """The spacing sets resolution only: the estimates agree to within the
    spacing at every step of sustained contact but a few; the median error
    meets its goal and the 95th percentile is within twice the oracle's
    (the best any choice among the exact zero set could do)."""
    run = scene.run
    tw = scene.twists()
    sus = ps.sustained(run)
    ests = {}
    orc = None
    for s in SPACINGS:
        loc = vc.VelocityLocalizer(vc.Surface.from_link(scene.model, scene.link, spacing=s))
        if orc is None:
            orc = np.percentile(scene.errors(ps.oracle(scene, loc), sus), 95)
        est, _ = loc.localize_series(tw, run.in_contact, t=run.t)
        ests[s] = est
        e = scene.errors(est, sus)
        assert np.median(e) <= MEDIAN_GOAL[scene.kind], (scene.kind, s, np.median(e))
        assert np.percentile(e, 95) <= 2.0 * orc, (scene.kind, s, np.percentile(e, 95), orc)
    ref = ests[0.001]
    ax = list(scene.plane)
    for s, est in ests.items():
        d = np.linalg.norm(est[sus][:, ax] - ref[sus][:, ax], axis=1)
        off = np.mean(~(d <= max(s, 0.001)))
        assert off <= 0.01, (scene.kind, s, off)


def _flag_shift_agreement(scene: ps.Scene, shifts) -> None:
    run = scene.run
    tw = scene.twists()
    loc = vc.VelocityLocalizer(vc.Surface.from_link(scene.model, scene.link, spacing=0.002))
    t_impact = run.t[np.argmax(run.in_contact)]
    t_end = run.t[len(run.t) - 1 - np.argmax(run.in_contact[::-1])]
    later = (run.t > t_impact + 0.1) & (run.t < t_end - 0.05) & run.in_contact
    ref, _ = loc.localize_series(tw, run.in_contact, t=run.t)
    ax = list(scene.plane)
    for shift_ms in shifts:
        k = shift_ms  # 1 kHz: one step a millisecond
        flags = np.roll(run.in_contact, k)
        if k > 0:
            flags[:k] = False
        else:
            flags[k:] = False
        est, _ = loc.localize_series(tw, flags, t=run.t)
        d = np.linalg.norm(est[later][:, ax] - ref[later][:, ax], axis=1)
        # Measured: at least 98% of the steps on every scene (docs/ACCURACY.md).
        assert np.mean(d <= 1e-3) >= 0.97, (scene.kind, shift_ms)


def test_flag_timing_does_not_change_the_answer(scene) -> None:
    """A contact flag up to 50 ms late or 20 ms early gives the same
    estimates from 100 ms after the impact on."""
    _flag_shift_agreement(scene, [-20, -5, -1, 1, 5, 20, 50])


def test_ambiguity_comes_with_alternatives(scene) -> None:
    run = scene.run
    tw = scene.twists()
    loc = vc.VelocityLocalizer(vc.Surface.from_link(scene.model, scene.link, spacing=0.002))
    est, _, flags, alt = loc.localize_series(
        tw, run.in_contact.astype(int), t=run.t, return_flags=True, return_alternatives=True
    )
    flags = np.array(flags)
    p = alt["probability"]
    assert np.isnan(p[~run.in_contact]).all()
    inc = run.in_contact & ~np.isnan(est[:, 0])
    assert ((p[inc] > 0) & (p[inc] <= 1)).all()
    amb = flags == "ambiguous"
    # An ambiguous step names its runner-up, whose odds are not negligible.
    assert np.isfinite(alt["alternatives"][amb, 0]).all()
    assert (alt["alternative_probability"][amb, 0] * 20 >= p[amb] - 1e-12).all()
    # A confident step's runner-up has less than a twentieth of its odds.
    sure = inc & ~amb
    runner = np.nan_to_num(alt["alternative_probability"][sure, 0])
    assert (runner * 20 < p[sure]).all()
    assert (p[sure] > 0.5).all()


def _jittered_minitaur(tmp_path: Path, seed: int = 0) -> vc.RobotModel:
    """pybullet_data's minitaur with every origin's rpy moved by up to
    1e-3 rad (its collision shapes are primitives: no mesh to resolve)."""
    import re

    path = ps.minitaur_urdf()
    rng = np.random.default_rng(seed)

    def jitter(m) -> str:
        r, p, y = (float(v) for v in m.group(1).split())
        d = rng.uniform(-1e-3, 1e-3, 3)
        return f'rpy="{r + d[0]} {p + d[1]} {y + d[2]}"'

    out = tmp_path / "minitaur_jitter.urdf"
    out.write_text(re.sub(r'rpy="([^"]+)"', jitter, path.read_text()))
    return vc.RobotModel.from_urdf(str(out), package_dirs=[str(path.parent)])


def test_minitaur_as_shipped_keeps_its_planar_faces_unobservable(tmp_path) -> None:
    """pybullet_data's minitaur rounds pi/2 in its motor origins
    (rpy="1.57075 0 0"), which tilts the motor axes by 5e-5 rad from the
    knee's: the shank's faces normal to the leg plane must still count as
    unobservable, and perturbing the origins by 1e-3 rad must not change
    which faces count."""
    path = ps.minitaur_urdf()
    model = vc.RobotModel.from_urdf(str(path), package_dirs=[str(path.parent)])
    link = ps.MINITAUR_SHANK
    s = vc.Surface.from_link(model, link, spacing=0.002)
    obs = s.observable
    assert 0 < (~obs).sum() < len(s)
    s2 = vc.Surface.from_link(_jittered_minitaur(tmp_path), link, spacing=0.002)
    assert len(s2) == len(s)
    assert (s2.observable == obs).all()


def test_minitaur_answer_survives_urdf_rounding(tmp_path) -> None:
    """The stair scene, simulated with the URDF as shipped, localized with
    models whose every origin is off by up to 1e-3 rad (three draws). Such
    a model is wrong by that much, and its zero set moves by the error in
    `c_n` over the turning rate: where the shank turns faster than
    0.1 rad/s the estimates agree with the shipped model's within 2 mm
    (measured: within 1.7 mm, the median 0.2-0.5 mm); everywhere they meet
    the same goals against the truth (measured medians 0.2-0.7 mm, 95th
    percentiles 1.9-5.4 mm, against 0.5 and 4.2 mm as shipped)."""
    sc = ps.scene("minitaur")
    run = sc.run
    sus = ps.sustained(run)
    loc = vc.VelocityLocalizer(vc.Surface.from_link(sc.model, sc.link, spacing=0.002))
    ref, _ = loc.localize_series(sc.twists(), run.in_contact, t=run.t)
    orc = np.percentile(sc.errors(ps.oracle(sc, loc), sus), 95)
    turning = sus & (np.linalg.norm(sc.twists()[:, 3:], axis=1) > 0.1)
    assert turning.sum() > 0.7 * sus.sum()
    ax = list(sc.plane)
    for seed in range(3):
        m2 = _jittered_minitaur(tmp_path, seed)
        loc2 = vc.VelocityLocalizer(vc.Surface.from_link(m2, sc.link, spacing=0.002))
        est, _ = loc2.localize_series(m2.link_twists(sc.link, run.q, run.qd), run.in_contact, t=run.t)
        d = np.linalg.norm(est[turning][:, ax] - ref[turning][:, ax], axis=1)
        assert np.mean(d <= 2e-3) >= 0.97, (seed, np.percentile(d, [50, 95, 100]))
        e = sc.errors(est, sus)
        assert np.median(e) <= MEDIAN_GOAL["minitaur"] and np.percentile(e, 95) <= 2.0 * orc, seed


@pytest.mark.parametrize("robot", ["panda", "solo12"])
def test_mesh_sample_counts_mean_what_they_say(robot, erd) -> None:
    """``count`` is the number of face samples, within 20%, on every mesh
    link of example-robot-data's panda and solo12, however the CAD meshes
    are triangulated."""
    root = erd
    urdf = {
        "panda": root / "panda_description" / "urdf" / "panda.urdf",
        "solo12": root / "solo_description" / "robots" / "solo12.urdf",
    }[robot]
    model = vc.RobotModel.from_urdf(str(urdf), package_dirs=[str(root.parent)], floating_base=robot == "solo12")
    checked = 0
    for link in model.link_names:
        try:
            s = vc.Surface.from_link(model, link, count=2000)
        except ValueError:
            continue  # no collision geometry
        except OSError:
            continue  # a mesh file the loader cannot read (reported, not silently)
        faces = int((s.kinds == 0).sum())
        assert 1600 <= faces <= 2400, (link, faces)
        checked += 1
    assert checked >= 4


def test_motion_plane_tells_planar_links_from_spatial_ones(leg, erd) -> None:
    """The planar leg's shin moves in the plane normal to z; the panda's
    hand does not move in any plane."""
    n = vc.Surface.from_link(leg, "shin", spacing=0.005).motion_plane
    assert n is not None
    np.testing.assert_allclose(np.abs(n), [0, 0, 1], atol=1e-9)
    panda = vc.RobotModel.from_urdf(str(erd / "panda_description/urdf/panda.urdf"), package_dirs=[str(erd.parent)])
    assert vc.Surface.from_link(panda, "panda_link7", count=500).motion_plane is None
