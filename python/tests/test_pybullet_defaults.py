"""The default localizer on data from a second simulator (PyBullet) and on
robot descriptions as they ship: answers that must not change with
parameters that should not matter (sample spacing, flag timing, URDF
rounding), and sample counts that mean what they say."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pybullet_scenes as ps
import velcontact as vc

pybullet_data = pytest.importorskip("pybullet_data")

SPACINGS = [0.0005, 0.001, 0.002, 0.003, 0.005, 0.01]


@pytest.fixture(scope="module")
def leg() -> vc.RobotModel:
    return vc.RobotModel.from_urdf_string(ps.urdf())


@pytest.fixture(scope="module", params=["cylinder", "wall_edge"])
def scene(request, tmp_path_factory) -> tuple[str, ps.Run]:
    return request.param, ps.simulate(request.param, tmp=tmp_path_factory.mktemp("pb"))


def errors(est: np.ndarray, run: ps.Run, mask: np.ndarray) -> np.ndarray:
    """In-plane error (the scene is planar about z), 1 m where there is no estimate."""
    e = np.linalg.norm(est[mask, :2] - run.contact_link[mask, :2], axis=1)
    return np.where(np.isnan(e), 1.0, e)


def test_the_scene_slides_along_the_shin(scene) -> None:
    kind, run = scene
    sus = ps.sustained(run)
    assert sus.sum() > 1000
    xs = run.contact_link[sus, 0]
    assert xs.min() < 0.115 and xs.max() > 0.29, "the contact slides from x = 0.11 m to the tip"


def test_same_answer_at_every_spacing(scene, leg) -> None:
    """The spacing sets resolution only: the estimates agree to within the
    spacing at every step of sustained contact but a few, and the median
    error is that of a hard contact."""
    kind, run = scene
    tw = leg.link_twists("shin", run.q, run.qd)
    sus = ps.sustained(run)
    ests = {}
    for s in SPACINGS:
        loc = vc.VelocityLocalizer(vc.Surface.from_link(leg, "shin", spacing=s))
        est, _ = loc.localize_series(tw, run.in_contact, t=run.t)
        ests[s] = est
        assert np.median(errors(est, run, sus)) <= 0.5e-3, (kind, s)
    ref = ests[0.001]
    for s, est in ests.items():
        d = np.linalg.norm(est[sus, :2] - ref[sus, :2], axis=1)
        off = np.mean(~(d <= max(s, 0.001)))
        assert off <= 0.01, (kind, s, off)


def _flag_shift_agreement(scene, leg, shifts) -> None:
    kind, run = scene
    tw = leg.link_twists("shin", run.q, run.qd)
    loc = vc.VelocityLocalizer(vc.Surface.from_link(leg, "shin", spacing=0.002))
    t_impact = run.t[np.argmax(run.in_contact)]
    t_end = run.t[len(run.t) - 1 - np.argmax(run.in_contact[::-1])]
    later = (run.t > t_impact + 0.1) & (run.t < t_end - 0.05) & run.in_contact
    ref, _ = loc.localize_series(tw, run.in_contact, t=run.t)
    for shift_ms in shifts:
        k = shift_ms  # 1 kHz: one step a millisecond
        flags = np.roll(run.in_contact, k)
        if k > 0:
            flags[:k] = False
        else:
            flags[k:] = False
        est, _ = loc.localize_series(tw, flags, t=run.t)
        d = np.linalg.norm(est[later, :2] - ref[later, :2], axis=1)
        # Measured: at least 98% of the steps on either scene (docs/ACCURACY.md).
        assert np.mean(d <= 1e-3) >= 0.97, (kind, shift_ms)


def test_flag_timing_does_not_change_the_answer(scene, leg) -> None:
    """A contact flag up to 50 ms late or 20 ms early gives the same
    estimates from 100 ms after the impact on."""
    _flag_shift_agreement(scene, leg, [-20, -5, -1, 1, 5, 20, 50])


def test_ambiguity_comes_with_alternatives(scene, leg) -> None:
    kind, run = scene
    tw = leg.link_twists("shin", run.q, run.qd)
    loc = vc.VelocityLocalizer(vc.Surface.from_link(leg, "shin", spacing=0.002))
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


def test_minitaur_as_shipped_keeps_its_planar_faces_unobservable() -> None:
    """pybullet_data's minitaur rounds pi/2 in its motor origins
    (rpy="1.57075 0 0"), which tilts the motor axes by 5e-5 rad from the
    knee's: the shank's faces normal to the leg plane must still count as
    unobservable, and perturbing the origins by 1e-3 rad must not change
    which faces count."""
    path = Path(pybullet_data.getDataPath()) / "quadruped" / "minitaur.urdf"
    model = vc.RobotModel.from_urdf(str(path), package_dirs=[str(path.parent)])
    link = "lower_leg_front_leftR_link"
    s = vc.Surface.from_link(model, link, spacing=0.002)
    obs = s.observable
    assert 0 < (~obs).sum() < len(s)
    text = path.read_text()
    rng = np.random.default_rng(0)

    def jitter(m) -> str:
        r, p, y = (float(v) for v in m.group(1).split())
        d = rng.uniform(-1e-3, 1e-3, 3)
        return f'rpy="{r + d[0]} {p + d[1]} {y + d[2]}"'

    import re

    perturbed = re.sub(r'rpy="([^"]+)"', jitter, text)
    tmp = path.parent / "_velcontact_minitaur_jitter.urdf"
    try:
        tmp.write_text(perturbed)
        m2 = vc.RobotModel.from_urdf(str(tmp), package_dirs=[str(path.parent)])
    finally:
        tmp.unlink(missing_ok=True)
    s2 = vc.Surface.from_link(m2, link, spacing=0.002)
    assert len(s2) == len(s)
    assert (s2.observable == obs).all()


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
