"""The real `velcontact` binary on a log written by the real ROS 2 MCAP
writer (`mcap-ros2-support`), its outputs read back by the real readers."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples" / "arm"))
import make_log  # noqa: E402


@pytest.fixture(scope="module")
def binary() -> Path:
    subprocess.run(["cargo", "build", "-q", "-p", "velcontact-cli"], cwd=ROOT, check=True)
    return ROOT / "target" / "debug" / "velcontact"


@pytest.mark.parametrize("with_velocity", [True, False])
def test_localize_a_ros2_log(binary: Path, tmp_path: Path, with_velocity: bool) -> None:
    log = tmp_path / "arm.mcap"
    make_log.write(log, duration=0.8, with_velocity=with_velocity)
    (tmp_path / "arm.urdf").write_text(make_log.mujoco_scenes.URDF)
    out_csv, out_mcap = tmp_path / "est.csv", tmp_path / "est.mcap"
    r = subprocess.run(
        [binary, "localize", log, "--urdf", tmp_path / "arm.urdf", "--link", "fore",
         "--contact-topic", "/contact", "--csv", out_csv, "-o", out_mcap],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr
    truth = {m.log_time_ns: m.ros_msg.point for m in read_ros2_messages(log, topics=["/ground_truth/contact"])}
    est = {m.log_time_ns: m.ros_msg for m in read_ros2_messages(out_mcap)}
    assert {m.channel.topic for m in read_ros2_messages(out_mcap)} == {"/velcontact/fore/contact"}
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
