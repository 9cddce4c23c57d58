"""The log API and the fleet runner, timed on long logs of the bundled arm
(``examples/arm/make_log.py --messages N``: the same second of motion
cycled, a joint state and a contact flag every 2 ms), link ``fore`` with
the contact topic, the default method (the contact tracker), two threads:

* ``velcontact localize`` (the release binary) to a CSV, and to Parquet;
* ``velcontact.localize_log`` in process (a ``pyarrow.Table``) against the
  binary to CSV, in interleaved rounds (goal: within 10%);
* the binary's peak resident memory against the log's length (the log
  is streamed: it should not grow);
* ``velcontact.fleet.localize_logs`` over 8 logs with 1 and 2 Ray
  workers: the speed-up, and Ray's overhead per log against the same logs
  run one after the other in process.

    .venv/bin/python benches/python/log_api.py [--messages 200000] [--rounds 5]
        [--only-fleet | --no-fleet]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples" / "arm"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import velcontact as vc  # noqa: E402
from interleave import interleaved  # noqa: E402
from make_log import write_long  # noqa: E402

URDF = ROOT / "examples" / "arm" / "arm.urdf"
ARGS = ["--urdf", str(URDF), "--link", "fore", "--contact-topic", "/contact"]


def binary() -> Path:
    subprocess.run(["cargo", "build", "-q", "--release", "-p", "velcontact-cli"], cwd=ROOT, check=True)
    return ROOT / "target" / "release" / "velcontact"


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def peak_rss_mb(cmd: list[str]) -> float:
    """The peak resident memory of `cmd` (MB), as the command reports it
    with `-v` (the kernel's high-water mark; a forked child's rusage would
    count the Python parent's pages)."""
    r = subprocess.run([*cmd, "-v"], check=True, capture_output=True, text=True)
    line = next(x for x in r.stderr.splitlines() if "peak memory" in x)
    return float(line.split("peak memory ")[1].split()[0])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--messages", type=int, default=200_000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--fleet-logs", type=int, default=8)
    ap.add_argument("--only-fleet", action="store_true", help="time the fleet runner alone")
    ap.add_argument("--no-fleet", action="store_true", help="skip the fleet runner")
    a = ap.parse_args()
    b = str(binary())
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        log = d / "long.mcap"
        write_long(log, a.messages)
        n = a.messages
        print(f"log: {n} joint states ({log.stat().st_size / 1e6:.1f} MB)")
        if not a.only_fleet:
            single(b, log, d, a.rounds, n)
        if not a.no_fleet:
            fleet_runs(log, d, a.fleet_logs)


def single(b: str, log: Path, d: Path, rounds: int, n: int) -> None:
    """The binary to CSV and to Parquet, localize_log against the binary,
    and the binary's peak memory against the log's length."""
    csv, pq = str(d / "o.csv"), str(d / "o.parquet")
    t_csv, t_pq = interleaved(
        rounds,
        lambda: timed([b, "localize", str(log), *ARGS, "--csv", csv]),
        lambda: timed([b, "localize", str(log), *ARGS, "--parquet", pq]),
    )
    for what, ts in (("CSV", t_csv), ("Parquet", t_pq)):
        print(f"binary to {what}: {n / min(ts) / 1e3:.0f} k msg/s (median {n / statistics.median(ts) / 1e3:.0f} k)")
    print(f"Parquet {Path(pq).stat().st_size / 1e6:.1f} MB, CSV {Path(csv).stat().st_size / 1e6:.1f} MB")

    def in_process() -> float:
        t0 = time.perf_counter()
        vc.localize_log(log, URDF, "fore", contact_topic="/contact", progress=False)
        return time.perf_counter() - t0

    t_py, t_bin = interleaved(rounds, in_process, lambda: timed([b, "localize", str(log), *ARGS, "--csv", csv]))
    ratios = [p / q for p, q in zip(t_py, t_bin)]
    print(
        f"localize_log / binary to CSV: median {statistics.median(ratios):.3f} "
        f"(range {min(ratios):.3f}-{max(ratios):.3f}); localize_log {n / min(t_py) / 1e3:.0f} k msg/s"
    )
    for m in (10**5, 10**6, 10**7):
        big = d / f"rss{m}.mcap"
        write_long(big, m)
        rss = peak_rss_mb([b, "localize", str(big), *ARGS, "--csv", csv])
        print(f"peak RSS, {m} joint states: {rss:.0f} MB")
        big.unlink()


def fleet_runs(log: Path, d: Path, count: int) -> None:
    """The fleet runner over `count` copies of `log`, with 1 and 2 Ray
    workers, against the same logs one after the other in process."""
    import ray
    from velcontact import fleet

    logs = []
    for i in range(count):
        p = d / f"fleet{i}.mcap"
        p.write_bytes(log.read_bytes())
        logs.append(str(p))
    t0 = time.perf_counter()
    for p in logs:
        vc._velcontact.localize_file([p, *ARGS, "--parquet", str(d / "seq.parquet")])
    serial = time.perf_counter() - t0
    print(f"{count} logs one after the other in process (two threads): {serial:.2f} s")
    walls, busy = {}, {}
    for workers in (1, 2):
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        try:
            t0 = time.perf_counter()
            s = fleet.localize_logs(logs, URDF, "fore", output_dir=d / f"ds{workers}", contact_topic="/contact")
            walls[workers] = time.perf_counter() - t0
        finally:
            ray.shutdown()
        assert all(x["status"] == "ok" for x in s), s
        busy[workers] = sum(x["seconds"] for x in s)
        task = statistics.median(x["seconds"] for x in s)
        print(f"fleet, {workers} worker(s): {walls[workers]:.2f} s wall, median task {task:.2f} s (one thread each)")
    print(
        f"fleet speed-up 2 vs 1 workers: {walls[1] / walls[2]:.2f}x; Ray's overhead per log (1 worker: wall "
        f"less the tasks' own time): {(walls[1] - busy[1]) / count:.2f} s"
    )


if __name__ == "__main__":
    main()
