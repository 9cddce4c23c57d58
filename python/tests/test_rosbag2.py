"""The real `velcontact` binary on rosbag2 bags written by a third-party
writer (`rosbags`): folders with sqlite3 (`.db3`) and MCAP storage,
compressed by file and by message, split over several files, and a ROS 1
bag, which is refused with the command that converts it. Every readable
form of the bundled log must give the CSV of the MCAP file itself."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.writer import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore

ROOT = Path(__file__).resolve().parents[2]
ARM = ROOT / "examples" / "arm"
ARGS = ["--urdf", str(ARM / "arm.urdf"), "--link", "fore", "--contact-topic", "/contact"]


@pytest.fixture(scope="module")
def binary() -> Path:
    subprocess.run(["cargo", "build", "-q", "-p", "velcontact-cli"], cwd=ROOT, check=True)
    return ROOT / "target" / "debug" / "velcontact"


def messages() -> list[tuple[str, str, int, bytes]]:
    """The bundled log's messages as (topic, type, log time, CDR bytes)."""
    out = []
    with open(ARM / "arm.mcap", "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            assert schema is not None
            out.append((channel.topic, schema.name, message.log_time, message.data))
    return out


def write_bag(
    dst: Path,
    msgs: list[tuple[str, str, int, bytes]],
    storage: StoragePlugin,
    compression: CompressionMode | None = None,
) -> Path:
    """A rosbag2 folder of `msgs`, written by rosbags."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    w = Writer(dst, version=9, storage_plugin=storage)
    if compression is not None:
        w.set_compression(compression, CompressionFormat.ZSTD)
    w.open()
    conns = {}
    for topic, ty, t, data in msgs:
        if topic not in conns:
            conns[topic] = w.add_connection(topic, ty, typestore=store)
        w.write(conns[topic], t, data)
    w.close()
    return dst


def localize(binary: Path, log: Path, csv: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [binary, "localize", log, *ARGS, "--csv", csv], capture_output=True, text=True
    )


@pytest.fixture(scope="module")
def reference(binary: Path, tmp_path_factory: pytest.TempPathFactory) -> str:
    out = tmp_path_factory.mktemp("ref") / "ref.csv"
    r = localize(binary, ARM / "arm.mcap", out)
    assert r.returncode == 0, r.stderr
    return out.read_text()


@pytest.mark.parametrize(
    ("storage", "compression"),
    [
        (StoragePlugin.SQLITE3, None),
        (StoragePlugin.MCAP, None),
        (StoragePlugin.SQLITE3, CompressionMode.MESSAGE),
        (StoragePlugin.SQLITE3, CompressionMode.FILE),
        (StoragePlugin.MCAP, CompressionMode.FILE),
    ],
)
def test_a_bag_folder_gives_the_csv_of_its_mcap(
    binary: Path,
    reference: str,
    tmp_path: Path,
    storage: StoragePlugin,
    compression: CompressionMode | None,
) -> None:
    bag = write_bag(tmp_path / "bag", messages(), storage, compression)
    r = localize(binary, bag, tmp_path / "out.csv")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out.csv").read_text() == reference
    assert "500 steps" in r.stderr


def test_a_db3_file_alone(binary: Path, reference: str, tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "bag", messages(), StoragePlugin.SQLITE3)
    (db3,) = bag.glob("*.db3")
    r = localize(binary, db3, tmp_path / "out.csv")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out.csv").read_text() == reference


def test_a_bag_split_over_files_reads_them_in_order(
    binary: Path, reference: str, tmp_path: Path
) -> None:
    msgs = messages()
    half = len(msgs) // 2
    a = write_bag(tmp_path / "a", msgs[:half], StoragePlugin.SQLITE3)
    b = write_bag(tmp_path / "b", msgs[half:], StoragePlugin.SQLITE3)
    shutil.copy(b / "b.db3", a / "a_1.db3")
    meta = (a / "metadata.yaml").read_text()
    assert "  - a.db3\n" in meta
    (a / "metadata.yaml").write_text(meta.replace("  - a.db3\n", "  - a.db3\n  - a_1.db3\n", 1))
    r = localize(binary, a, tmp_path / "out.csv")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out.csv").read_text() == reference
    info = subprocess.run([binary, "info", a], capture_output=True, text=True)
    assert info.returncode == 0, info.stderr
    assert any(
        line.startswith("/joint_states") and " 500 " in line for line in info.stdout.splitlines()
    ), info.stdout


def test_a_ros1_bag_names_the_conversion(binary: Path, tmp_path: Path) -> None:
    bag = tmp_path / "old.bag"
    store = get_typestore(Stores.ROS1_NOETIC)
    with Writer1(bag) as w:
        conn = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        # Any bytes: the bag must be refused before a message is read.
        w.write(conn, 1, bytes(16))
    commands: list[list[str | Path]] = [["localize", bag, *ARGS], ["info", bag]]
    for cmd in commands:
        r = subprocess.run([binary, *cmd], capture_output=True, text=True)
        assert r.returncode != 0
        assert "ROS 1 bag" in r.stderr and "rosbags-convert" in r.stderr, r.stderr
        assert str(bag) in r.stderr


def test_a_folder_that_is_not_a_bag(binary: Path, tmp_path: Path) -> None:
    r = localize(binary, tmp_path, tmp_path / "x.csv")
    assert r.returncode != 0
    assert "no metadata.yaml" in r.stderr and str(tmp_path) in r.stderr


def test_a_bag_whose_file_is_missing(binary: Path, tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "bag", messages()[:50], StoragePlugin.SQLITE3)
    (bag / "bag.db3").unlink()
    r = localize(binary, bag, tmp_path / "x.csv")
    assert r.returncode != 0
    assert "metadata.yaml" in r.stderr and "bag.db3" in r.stderr and "does not exist" in r.stderr
