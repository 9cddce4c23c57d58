"""The Python API: inputs, errors, loop closures, batch and threads, stubs."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import velcontact as vc
from conftest import EXAMPLES, FIXTURES, REPO

SOLO = FIXTURES / "solo12.urdf"


@pytest.fixture(scope="module")
def solo() -> vc.RobotModel:
    return vc.RobotModel.from_urdf(SOLO)


def test_properties(solo: vc.RobotModel) -> None:
    assert solo.nq == solo.nv == 12
    assert solo.joint_names[:3] == ["FL_HAA", "FL_HFE", "FL_KFE"]
    assert "FL_FOOT" in solo.link_names
    assert solo.root_link == "base_link"
    assert solo.position_limits.shape == (12, 2)
    assert not solo.floating_base
    assert "nq=12" in repr(solo)


def test_lists_and_int_arrays_are_accepted(solo: vc.RobotModel) -> None:
    a = solo.link_pose("FL_FOOT", [0] * 12)
    b = solo.link_pose("FL_FOOT", np.zeros(12, dtype=np.int32))
    c = solo.link_pose("FL_FOOT", np.zeros((12, 2))[:, 0])  # non-contiguous view
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    assert a.dtype == np.float64 and a.shape == (4, 4)


def test_fortran_ordered_batch_is_read_correctly(solo: vc.RobotModel) -> None:
    rng = np.random.default_rng(3)
    Q = rng.uniform(-1, 1, (20, 12))
    np.testing.assert_array_equal(solo.link_poses("FL_FOOT", np.asfortranarray(Q)), solo.link_poses("FL_FOOT", Q))


def test_errors_are_specific(solo: vc.RobotModel) -> None:
    with pytest.raises(FileNotFoundError, match="nope.urdf"):
        vc.RobotModel.from_urdf("/nope/nope.urdf")
    with pytest.raises(vc.UrdfError, match="XML error"):
        vc.RobotModel.from_urdf_string("<robot name='x'><link name='a'>")
    with pytest.raises(vc.UnknownLinkError, match="did you mean 'FL_FOOT'"):
        solo.link_pose("FL_FOT", np.zeros(12))
    with pytest.raises(vc.ShapeError, match=r"q: expected shape \(12,\), got shape \(11,\)"):
        solo.link_pose("FL_FOOT", np.zeros(11))
    with pytest.raises(vc.ShapeError, match=r"expected shape \(T, 12\)"):
        solo.link_poses("FL_FOOT", np.zeros(12))
    q = np.zeros(12)
    q[3] = np.nan
    with pytest.raises(vc.NonFiniteError, match="index 3"):
        solo.link_twist("FL_FOOT", q, np.zeros(12))
    with pytest.raises(vc.InvalidInputError, match="fixed-base"):
        solo.link_twist("FL_FOOT", np.zeros(12), np.zeros(12), base_twist=np.zeros(6))
    with pytest.raises(vc.InvalidInputError, match="rotation block"):
        solo.link_pose("FL_FOOT", np.zeros(12), base_pose=np.diag([2.0, 1, 1, 1]))
    with pytest.raises(vc.InvalidInputError, match="unit quaternion"):
        solo.link_pose("FL_FOOT", np.zeros(12), base_pose=[0, 0, 0, 0, 0, 0, 2])
    with pytest.raises(vc.ShapeError, match=r"\(4, 4\) or \(7,\)"):
        solo.link_pose("FL_FOOT", np.zeros(12), base_pose=np.zeros(6))
    with pytest.raises(vc.InvalidInputError, match="frame"):
        solo.body_jacobian("FL_FOOT", np.zeros(12), frame="body")  # type: ignore[arg-type]
    # All of them are ValueErrors for callers that catch broadly.
    assert issubclass(vc.ShapeError, ValueError) and issubclass(vc.UnknownLinkError, ValueError)


def test_missing_mesh_is_reported_when_used() -> None:
    m = vc.RobotModel.from_urdf(FIXTURES / "mimic_gripper.urdf", package_dirs=["/opt/none"])
    palm = m.collisions("palm")
    assert [c["type"] for c in palm] == ["sphere", "mesh"]
    with pytest.raises(vc.MeshNotFoundError, match="/opt/none/gripper_description/meshes/palm.stl") as e:
        m.resolve_mesh("palm", palm[1]["filename"])
    assert isinstance(e.value, FileNotFoundError)
    upper = m.collisions("upper")[0]
    assert upper["type"] == "cylinder" and upper["radius"] == 0.03
    np.testing.assert_allclose(upper["origin"][:3, 3], [0, 0, 0.15])


def test_mesh_resolves_from_package_dirs(tmp_path: Path) -> None:
    (tmp_path / "gripper_description/meshes").mkdir(parents=True)
    (tmp_path / "gripper_description/meshes/palm.stl").write_text("solid x\nendsolid x\n")
    m = vc.RobotModel.from_urdf(FIXTURES / "mimic_gripper.urdf", package_dirs=[tmp_path])
    got = m.resolve_mesh("palm", "package://gripper_description/meshes/palm.stl")
    assert Path(got) == tmp_path / "gripper_description/meshes/palm.stl"


def fivebar_closed_form(q1: float, q2: float, l1: float = 0.08, l2: float = 0.15) -> np.ndarray:
    a = l1 * np.array([np.cos(q1), np.sin(q1)])
    b = l1 * np.array([np.cos(q2), np.sin(q2)])
    d = np.linalg.norm(b - a)
    u = (b - a) / d
    h = np.sqrt(l2**2 - d**2 / 4)
    cands = [a + u * d / 2 + s * h * np.array([-u[1], u[0]]) for s in (1, -1)]
    return max(cands, key=np.linalg.norm)


def test_fivebar_loop_closure_from_motor_encoders() -> None:
    m = vc.RobotModel.from_urdf(EXAMPLES / "fivebar" / "fivebar.urdf")
    m.add_loop_closure("distal_a", [0.15, 0, 0], "distal_b", [0.15, 0, 0], ["knee_a", "knee_b"])
    assert m.passive_joints == ["knee_a", "knee_b"]
    names = m.joint_names
    ia, ib, ka, kb = (names.index(n) for n in ("motor_a", "motor_b", "knee_a", "knee_b"))
    q = np.zeros(4)
    q[ka], q[kb] = -1.0, 1.0  # initial guess on the "knee out" branch
    for q1 in np.linspace(0.6, 1.4, 9):
        q[ia], q[ib] = q1, -q1 + 0.3
        q = m.solve_loop(q)
        np.testing.assert_allclose(m.link_pose("foot", q)[:2, 3], fivebar_closed_form(q[ia], q[ib]), atol=1e-9)
        qd = np.zeros(4)
        qd[ia], qd[ib] = 1.0, 0.5
        qd = m.solve_loop_velocities(q, qd)
        h = 1e-6
        fd = (fivebar_closed_form(q[ia] + h, q[ib] + 0.5 * h) - fivebar_closed_form(q[ia] - h, q[ib] - 0.5 * h)) / (
            2 * h
        )
        tw = m.link_twist("foot", q, qd)
        r = m.link_pose("foot", q)[:3, :3]
        np.testing.assert_allclose((r @ tw[:3])[:2], fd, atol=1e-6)
    with pytest.raises(vc.ConvergenceError):
        far = vc.RobotModel.from_urdf(EXAMPLES / "fivebar" / "fivebar.urdf")
        far.add_loop_closure("distal_a", [0.15, 0, 0], "proximal_b", [0.5, 0, 0], ["knee_a"])
        far.solve_loop([0.0, 0.0, 1.0, 0.0])


def test_batch_releases_gil_and_threads_agree(solo: vc.RobotModel) -> None:
    rng = np.random.default_rng(4)
    Q = rng.uniform(-1, 1, (2000, 12))
    QD = rng.normal(size=(2000, 12))
    ref = solo.link_twists("HL_FOOT", Q, QD)
    results: list[np.ndarray] = []

    def work() -> None:
        results.append(solo.link_twists("HL_FOOT", Q, QD))
        for t in range(0, 2000, 400):
            np.testing.assert_allclose(solo.link_twist("HL_FOOT", Q[t], QD[t]), ref[t], atol=0, rtol=0)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 4
    for r in results:
        np.testing.assert_array_equal(r, ref)


def test_stubs_match_the_compiled_module() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "velcontact._velcontact"],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_frames_by_name(solo: vc.RobotModel) -> None:
    """``link_jacobian`` and ``point_jacobian(frame=...)`` name the frame;
    ``body_jacobian`` and ``world_aligned`` are the same calls under their
    earlier names."""
    import typing

    from velcontact.types import Frame

    rng = np.random.default_rng(4)
    q = rng.uniform(-1, 1, 12)
    for frame in typing.get_args(Frame):
        j = solo.link_jacobian("FL_FOOT", q, frame=frame)
        np.testing.assert_array_equal(j, solo.body_jacobian("FL_FOOT", q, frame=frame))
        batch = solo.link_jacobians("FL_FOOT", q[None], frame=frame)
        np.testing.assert_array_equal(batch, solo.body_jacobians("FL_FOOT", q[None], frame=frame))
        np.testing.assert_allclose(batch[0], j, atol=1e-12)
    c = np.array([0.01, -0.02, 0.03])
    local = solo.point_jacobian("FL_FOOT", c, q)
    world = solo.point_jacobian("FL_FOOT", c, q, world_aligned=True)
    np.testing.assert_array_equal(solo.point_jacobian("FL_FOOT", c, q, frame="local"), local)
    for world_frame in typing.get_args(Frame)[1:]:
        np.testing.assert_array_equal(solo.point_jacobian("FL_FOOT", c, q, frame=world_frame), world)
    # The local point Jacobian is the link Jacobian's point velocity map.
    jl = solo.link_jacobian("FL_FOOT", q)
    hat = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    np.testing.assert_allclose(local, jl[:3] - hat @ jl[3:], atol=1e-12)
    with pytest.raises(vc.InvalidInputError, match="frame"):
        solo.point_jacobian("FL_FOOT", c, q, frame="body")  # type: ignore[arg-type]


def test_alternatives_are_objects_with_the_old_keys(panda) -> None:
    # At rest with a contact at every step, no evidence singles a link
    # out: the contact comes with alternatives.
    _, model = panda
    e = vc.ContactEstimator(model, detect="always")
    contacts = e.step(np.zeros(model.nq), np.zeros(model.nv), t=0.0)
    alts = [a for c in contacts for a in c.alternatives]
    assert alts, contacts
    a = alts[0]
    assert isinstance(a, vc.Alternative)
    assert a.link in model.link_names and a.point.shape == (3,) and a.point_world.shape == (3,)
    assert 0.0 <= a.probability <= 1.0
    assert repr(a).startswith(f'Alternative(link="{a.link}"')
    with pytest.warns(DeprecationWarning, match=r"use \.link"):
        assert a["link"] == a.link
    with pytest.warns(DeprecationWarning):
        np.testing.assert_array_equal(a["point_world"], a.point_world)
    with pytest.warns(DeprecationWarning), pytest.raises(KeyError, match="nope"):
        a["nope"]  # type: ignore[index]


def test_time_that_goes_back_is_refused_naming_t(panda) -> None:
    # t = 1.0 then 0.5: an error that names t and the time it must pass,
    # in a step and in a whole run, and the estimator keeps its state.
    _, model = panda
    e = vc.ContactEstimator(model, detect="always")
    q, qd = np.zeros(model.nq), np.zeros(model.nv)
    e.step(q, qd, t=1.0)
    with pytest.raises(vc.InvalidInputError, match=r"t: expected a time after 1, got 0\.5"):
        e.step(q, qd, t=0.5)
    e.step(q, qd, t=1.001)
    fresh = vc.ContactEstimator(model, detect="always")
    with pytest.raises(vc.InvalidInputError, match=r"t: expected a time after 0\.002"):
        fresh.run(np.array([0.0, 0.002, 0.001]), np.zeros((3, model.nq)), np.zeros((3, model.nv)))
