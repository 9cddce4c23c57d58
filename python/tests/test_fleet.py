"""`velcontact.fleet` on a real local Ray instance (`ray.init(num_cpus=2)`):
logs of a fleet, among them a cut one, a corrupt one and one whose reads
fail, processed one task per log into one Parquet dataset partitioned by
log; every log reported, none dropped."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path

import pyarrow.dataset as pds
import pytest
import velcontact as vc
from velcontact import fleet

ray = pytest.importorskip("ray")

ROOT = Path(__file__).resolve().parents[2]
ARM = ROOT / "examples" / "arm"
LOG = ARM / "arm.mcap"
URDF = ARM / "arm.urdf"


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("fleet")
    for robot in ("r1", "r2"):
        (d / robot).mkdir()
        # Two robots' logs with the same name.
        shutil.copy(LOG, d / robot / "run.mcap")
    shutil.copy(LOG, d / "r1" / "morning.mcap")
    data = LOG.read_bytes()
    # Cut inside its first chunk: nothing usable survives.
    (d / "r2" / "cut.mcap").write_bytes(data[:3000])
    (d / "r2" / "junk.mcap").write_bytes(b"this is not a robot log\n" * 10)
    return d


def test_a_fleet_with_bad_logs_completes_and_reports_every_log(local_ray: None, logs: Path, tmp_path: Path) -> None:
    paths = [str(logs / "*" / "*.mcap"), "/proc/self/mem"]
    out = tmp_path / "dataset"
    s = fleet.localize_logs(
        paths, URDF, ["fore", "upper"], output_dir=out, contact_topic="/contact", max_retries=1
    )
    by_log = {Path(x["log"]).relative_to(logs).as_posix() if str(logs) in x["log"] else x["log"]: x for x in s}
    assert sorted(by_log) == sorted(
        ["r1/morning.mcap", "r1/run.mcap", "r2/cut.mcap", "r2/junk.mcap", "r2/run.mcap", "/proc/self/mem"]
    )
    for name in ("r1/morning.mcap", "r1/run.mcap", "r2/run.mcap"):
        assert by_log[name]["status"] == "ok", by_log[name]
        assert by_log[name]["steps"] == 500 and by_log[name]["skipped"] == 0
    assert by_log["r2/junk.mcap"]["status"] == "failed"
    assert "not an MCAP file" in by_log["r2/junk.mcap"]["error"]
    assert by_log["r2/cut.mcap"]["status"] == "failed"
    assert "no usable messages" in by_log["r2/cut.mcap"]["error"]
    # A read that fails is not the log's fault: retried by Ray, then
    # reported with its last error.
    mem = by_log["/proc/self/mem"]
    assert mem["status"] == "failed" and "failed 2 times" in mem["error"] and "OSError" in mem["error"], mem
    # Same-named logs get their own partitions.
    parts = {x["partition"] for x in s}
    assert len(parts) == len(s) and "morning" in parts
    assert all(p.startswith("run-") for p in parts if "run" in p)
    # One dataset, partitioned by log, with each log's rows as
    # localize_log gives them.
    table = pds.dataset(out, partitioning="hive").to_table()
    want = vc.localize_log(LOG, URDF, ["fore", "upper"], contact_topic="/contact", progress=False)
    ok = [x for x in s if x["status"] == "ok"]
    assert table.num_rows == len(ok) * want.num_rows
    for x in ok:
        got = pds.dataset(Path(x["output"])).to_table()
        assert got.equals(want.replace_schema_metadata(None))
    # No partition for a failed log, and the summary beside the data.
    assert sorted(p.name for p in out.iterdir() if p.name.startswith("log=")) == sorted(
        f"log={x['partition']}" for x in ok
    )
    assert json.loads((out / "_summary.json").read_text()) == s


def test_the_command_line_entry_point(
    local_ray: None, logs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ds"
    code = fleet.main(
        [str(logs / "r1" / "*.mcap"), "--urdf", str(URDF), "--link", "fore", "--output-dir", str(out),
         "--contact-topic", "/contact"]
    )
    err = capsys.readouterr().err
    assert code == 0, err
    assert "2 logs: 2 ok, 0 with skipped messages, 0 failed" in err
    assert pds.dataset(out, partitioning="hive").to_table().num_rows == 1000
    code = fleet.main(
        [str(logs / "r2" / "*.mcap"), "--urdf", str(URDF), "--link", "fore", "--output-dir", str(tmp_path / "ds2")]
    )
    assert code == 1
    assert "junk.mcap: failed" in capsys.readouterr().err


def test_a_pattern_that_matches_nothing_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="matches no log"):
        fleet.expand_logs(str(tmp_path / "*.mcap"))
