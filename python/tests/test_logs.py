"""`velcontact.read_joint_states` and `velcontact.localize_log` (the
command's pipeline in process) against third-party readers: the ROS 2 MCAP
reader of `mcap-ros2-support` for the joint states, the real binary's CSV
for the rows, pyarrow for the Parquet output, and a rosbag2 folder written
by `rosbags`."""

from __future__ import annotations

import gc
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import velcontact as vc
from mcap_ros2.reader import read_ros2_messages

ROOT = Path(__file__).resolve().parents[2]
ARM = ROOT / "examples" / "arm"
LOG = ARM / "arm.mcap"
URDF = ARM / "arm.urdf"
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="module")
def binary() -> Path:
    subprocess.run(["cargo", "build", "-q", "-p", "velcontact-cli"], cwd=ROOT, check=True)
    return ROOT / "target" / "debug" / "velcontact"


def run_binary(binary: Path, *args: str | Path) -> None:
    r = subprocess.run([binary, "localize", LOG, "--urdf", URDF, *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def csv_frame(path: Path) -> pd.DataFrame:
    # Empty fields are empty strings (a link the estimator did not name),
    # `nan` is NaN.
    return pd.read_csv(path, keep_default_na=False, na_values=["nan"], dtype={"t": str})


def assert_table_is_the_csv(table: pa.Table, csv: pd.DataFrame) -> None:
    df = table.to_pandas()
    assert list(df.columns) == ["t", "t_ns", *csv.columns[1:]]
    assert len(df) == len(csv)
    # The stamp: exact in t_ns, and the CSV's seconds within float64's
    # resolution at 1.7e9 s.
    secs = csv["t"].str.split(".", expand=True)
    ns = secs[0].astype(np.int64) * 1_000_000_000 + secs[1].astype(np.int64)
    np.testing.assert_array_equal(df["t_ns"].to_numpy(), ns.to_numpy())
    np.testing.assert_allclose(df["t"], csv["t"].astype(float), rtol=0, atol=1e-6)
    for col in csv.columns[1:]:
        got, want = df[col].to_numpy(), csv[col].to_numpy()
        if want.dtype.kind == "f":
            # The CSV rounds to 9 decimals.
            np.testing.assert_allclose(got.astype(float), want, rtol=0, atol=5.1e-10, err_msg=col)
        elif col == "in_contact":
            np.testing.assert_array_equal(got, want.astype(bool), err_msg=col)
        else:
            np.testing.assert_array_equal(got.astype(str), want.astype(str), err_msg=col)


def test_read_joint_states_matches_the_ros2_reader() -> None:
    msgs = [m.ros_msg for m in read_ros2_messages(LOG, topics=["/joint_states"])]
    t, names, q, qd, tau = vc.read_joint_states(LOG)
    assert names == list(msgs[0].name)
    stamps = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs])
    order = np.argsort(stamps, kind="stable")
    np.testing.assert_allclose(t, stamps[order] * 1e-9, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(q, np.array([m.position for m in msgs])[order])
    np.testing.assert_array_equal(qd, np.array([m.velocity for m in msgs])[order])
    # The log publishes no efforts: NaN rows.
    assert tau.shape == q.shape and np.isnan(tau).all()
    # Chosen joints, in the order asked.
    _, names2, q2, _, _ = vc.read_joint_states(LOG, joint_names=["elbow", "shoulder"])
    assert names2 == ["elbow", "shoulder"]
    np.testing.assert_array_equal(q2, q[:, [1, 0]])


def test_read_joint_states_names_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(vc.LogError, match=r'lack the joints asked for \["wrist"\]'):
        vc.read_joint_states(LOG, joint_names=["wrist"])
    with pytest.raises(vc.LogError, match=r"no usable messages on the joint topic '/js'.*/joint_states"):
        vc.read_joint_states(LOG, topic="/js")
    with pytest.raises(FileNotFoundError, match="nope.mcap"):
        vc.read_joint_states(tmp_path / "nope.mcap")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not a log at all")
    with pytest.raises(vc.LogError, match="bad.mcap: not an MCAP file"):
        vc.read_joint_states(bad)


def test_read_joint_states_of_a_rosbag2_folder(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin
    from test_rosbag2 import messages, write_bag

    bag = write_bag(tmp_path / "bag", messages(), StoragePlugin.SQLITE3)
    a = vc.read_joint_states(LOG)
    b = vc.read_joint_states(bag)
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
        else:
            assert x == y


@pytest.mark.parametrize(
    "links, args",
    [
        (["fore", "upper"], ["--contact-topic", "/contact"]),
        (["fore"], ["--contact-topic", "/contact", "--filter", "particle"]),
        (["auto"], ["--contact-topic", "/contact"]),
        (["auto"], ["--detect", "always"]),
    ],
)
def test_localize_log_is_the_command_csv_and_parquet(
    binary: Path, tmp_path: Path, links: list[str], args: list[str]
) -> None:
    csv, parquet = tmp_path / "out.csv", tmp_path / "out.parquet"
    flags = [a for link in links for a in ("--link", link)]
    run_binary(binary, *flags, *args, "--csv", csv, "--parquet", parquet)
    opts: dict[str, Any] = {"contact_topic": "/contact"} if "--contact-topic" in args else {}
    if "--filter" in args:
        opts["filter"] = "particle"
    if "--detect" in args:
        opts["detect"] = args[args.index("--detect") + 1]
    table = vc.localize_log(LOG, URDF, links if links != ["auto"] else "auto", progress=False, **opts)
    assert_table_is_the_csv(table, csv_frame(csv))
    written = pq.read_table(parquet)
    assert written.equals(table.replace_schema_metadata(None))
    assert written.schema.equals(table.schema, check_metadata=False)
    assert_table_is_the_csv(written, csv_frame(csv))
    # Nulls where the CSV says nan, never NaN.
    x = written.column("x")
    assert pa.compute.sum(pa.compute.is_nan(x.drop_null())).as_py() == 0


def test_auto_without_flags_or_efforts_is_refused(binary: Path, tmp_path: Path) -> None:
    """The bundled log has no efforts: with no contact topic the estimator
    cannot detect, and `always` (a contact at every step) is named, not
    chosen."""
    r = subprocess.run(
        [binary, "localize", LOG, "--urdf", URDF, "--link", "auto", "--csv", tmp_path / "o.csv"],
        capture_output=True,
        text=True,
    )
    assert r.returncode != 0
    assert "--detect always" in r.stderr and "no efforts" in r.stderr, r.stderr
    assert not (tmp_path / "o.csv").exists()
    with pytest.raises(vc.LogError, match="--detect always"):
        vc.localize_log(LOG, URDF, "auto", progress=False)


def test_parquet_alone_writes_no_csv(binary: Path, tmp_path: Path) -> None:
    out = tmp_path / "o.parquet"
    r = subprocess.run(
        [binary, "localize", LOG, "--urdf", URDF, "--link", "fore", "--parquet", out],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout == ""
    assert pq.read_metadata(out).num_rows == 500
    assert pq.read_metadata(out).row_group(0).column(0).compression == "ZSTD"


def test_batches_make_the_table_and_report_progress() -> None:
    whole = vc.localize_log(LOG, URDF, ["fore", "upper"], contact_topic="/contact", progress=False)
    seen: list[tuple[int, int]] = []
    batches = vc.localize_log(
        LOG, URDF, ["fore", "upper"], contact_topic="/contact", batch_size=97, progress=lambda d, n: seen.append((d, n))
    )
    got = list(batches)
    assert all(b.num_rows <= 97 for b in got) and len(got) == -(-whole.num_rows // 97)
    assert pa.Table.from_batches(got).equals(whole.replace_schema_metadata(None))
    assert batches.summary is not None and batches.summary["steps"] == 500
    assert batches.summary["in_contact"] == whole.column("in_contact").to_numpy().sum()
    assert seen[-1] == (500, 500)
    assert all(a[0] <= b[0] for a, b in zip(seen, seen[1:]))
    import json

    meta = json.loads(whole.schema.metadata[b"velcontact.summary"])
    assert meta["steps"] == 500 and meta["extra_names"] == ["gripper"]


def test_a_loaded_model_gives_the_same_rows() -> None:
    model = vc.RobotModel.from_urdf(URDF)
    a = vc.localize_log(LOG, URDF, "auto", contact_topic="/contact", progress=False)
    b = vc.localize_log(LOG, model, "auto", contact_topic="/contact", progress=False)
    assert a.equals(b)


def test_a_run_left_early_stops(tmp_path: Path) -> None:
    batches = vc.localize_log(LOG, URDF, "fore", contact_topic="/contact", batch_size=10, progress=False)
    it = iter(batches)
    assert next(it).num_rows == 10
    del it, batches
    gc.collect()
    # The next run is not held up by the one abandoned.
    assert vc.localize_log(LOG, URDF, "fore", progress=False).num_rows == 500


def test_options_are_checked_and_skips_reported() -> None:
    with pytest.raises(TypeError, match="unknown option 'speed'"):
        vc.localize_log(LOG, URDF, "fore", speed=1)
    with pytest.raises(vc.InvalidInputError, match="invalid value 'fast' for '--method"):
        vc.localize_log(LOG, URDF, "fore", method="fast")
    with pytest.raises(vc.UnknownLinkError, match="wrist"):
        vc.localize_log(LOG, URDF, "wrist")
    with pytest.raises(vc.LogError, match="no topic '/touch'"):
        vc.localize_log(LOG, URDF, "fore", contact_topic="/touch")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        t = vc.localize_log(LOG, URDF, "fore", windows=[(0.2, 0.4), (50, 60)], progress=False)
    assert t.num_rows == 500
    msgs = [str(x.message) for x in w if issubclass(x.category, vc.SkippedInputWarning)]
    assert len(msgs) == 1 and "--window 50:60 s holds no joint state" in msgs[0]
    flags = t.column("in_contact").to_numpy()
    secs = t.column("t").to_numpy() - t.column("t").to_numpy()[0]
    assert flags.any() and not flags[(secs < 0.19) | (secs > 0.41)].any()


def test_read_joint_states_in_the_models_order() -> None:
    # The log holds shoulder, elbow and a gripper the URDF lacks; with the
    # model, the columns are its q: ready for the estimator.
    model = vc.RobotModel.from_urdf(URDF)
    t, names, q, qd, tau = vc.read_joint_states(LOG, model=model)
    assert names == model.joint_names and q.shape == (len(t), model.nq)
    _, logged, q_all, qd_all, _ = vc.read_joint_states(LOG)
    cols = [logged.index(n) for n in names]
    np.testing.assert_array_equal(q, q_all[:, cols])
    np.testing.assert_array_equal(qd, qd_all[:, cols])
    est = vc.ContactEstimator(model, detect="always").run(t, q, qd)
    assert len(est["step"]) >= len(t)
    with pytest.raises(vc.InvalidInputError, match="joint_names or model"):
        vc.read_joint_states(LOG, joint_names=["elbow"], model=model)


def test_a_message_with_another_name_set_is_skipped_not_fatal(binary: Path, tmp_path: Path) -> None:
    # One corrupted name byte in one message (the 101st: messages count
    # from 1): that message is skipped and
    # reported; the log's other steps are kept (the command exits 3).
    sys.path.insert(0, str(ARM))
    import make_log
    from mcap_ros2.writer import Writer

    msgs = list(read_ros2_messages(LOG, topics=["/joint_states"]))
    bad = tmp_path / "one_bad_name.mcap"
    with bad.open("wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState", make_log.JOINT_STATE)
        for k, m in enumerate(msgs):
            r = m.ros_msg
            names = list(r.name)
            if k == 100:
                names[1] = "elbo\ufffd"
            msg = {
                "header": {"stamp": {"sec": r.header.stamp.sec, "nanosec": r.header.stamp.nanosec}, "frame_id": ""},
                "name": names,
                "position": list(r.position),
                "velocity": list(r.velocity),
                "effort": list(r.effort),
            }
            w.write_message("/joint_states", js, msg, log_time=m.log_time_ns, sequence=k)
        w.finish()
    lacks = r'message 101: the joint states lack the joints asked for \["elbow"\]'
    with pytest.warns(vc.SkippedInputWarning, match=lacks):
        t, names, q, _, _ = vc.read_joint_states(bad, joint_names=["shoulder", "elbow"])
    assert len(t) == len(msgs) - 1
    r = subprocess.run(
        [binary, "localize", bad, "--urdf", URDF, "--link", "auto", "--detect", "always", "--csv", tmp_path / "o.csv"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 3, r.stderr
    assert "message 101" in r.stderr and "elbow" in r.stderr, r.stderr
