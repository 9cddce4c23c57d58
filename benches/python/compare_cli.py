"""Side by side: ``velcontact localize`` (the release binary, end to end:
read, decode, kinematics, Algorithm 1 over a ~2,000-sample surface, the
tracker, a CSV on disk) against the reference a user would otherwise use, the Python
``mcap`` + ``mcap-ros2-support`` readers decoding the same log, on a log of
12-joint ``sensor_msgs/msg/JointState`` messages written by the real ROS 2
MCAP writer (zstd chunks), the chain of ``benches/benches/cli.rs``.

The rounds are interleaved and alternate which side goes first, because this
machine's speed drifts by tens of percent within minutes: each round's ratio
compares the two at one speed. The Python readers were first measured at
about 25,000-30,000 messages per second on the project's machine; the last column scales
velcontact's rate by the Python readers' rate in the same round, to that
reference speed (27,500 messages per second).

    .venv/bin/python benches/python/compare_cli.py [--rounds 8] [--messages 100000]
"""

from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap_ros2.reader import read_ros2_messages
from mcap_ros2.writer import Writer

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples" / "arm"))
from interleave import interleaved  # noqa: E402
from make_log import JOINT_STATE  # noqa: E402  (the msgdef the bundled log uses)

JOINTS = 12
REFERENCE_RATE = 27_500.0


def urdf() -> str:
    """The 12-joint chain of `benches/benches/cli.rs`: revolute joints about
    alternating z and y axes, 20 cm box links."""
    s = '<robot name="chain"><link name="l0"/>'
    for k in range(1, JOINTS + 1):
        axis = "0 1 0" if k % 2 == 0 else "0 0 1"
        s += (
            f'<joint name="j{k}" type="revolute"><parent link="l{k - 1}"/><child link="l{k}"/>'
            f'<origin xyz="0.05 0 0"/><axis xyz="{axis}"/>'
            '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
            f'<link name="l{k}"><collision><origin xyz="0.1 0 0"/>'
            '<geometry><box size="0.2 0.02 0.02"/></geometry></collision></link>'
        )
    return s + "</robot>"


def write_log(path: Path, n: int) -> None:
    """`n` joint states at 1 kHz, the motions of `benches/benches/cli.rs`."""
    t0_ns = 1_700_000_000_000_000_000
    names = [f"j{j}" for j in range(1, JOINTS + 1)]
    freqs = [1.0 + 0.1 * j for j in range(JOINTS)]
    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        for k in range(n):
            ns = t0_ns + k * 1_000_000
            t = k * 1e-3
            msg = {
                "header": {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": ""},
                "name": names,
                "position": [0.3 * math.sin(w * t) for w in freqs],
                "velocity": [0.3 * w * math.cos(w * t) for w in freqs],
                "effort": [],
            }
            w.write_message("/joint_states", schema, msg, log_time=ns, publish_time=ns)
        w.finish()


def python_rate(path: Path) -> float:
    """Messages per second read and decoded by `mcap-ros2-support` (each
    message is decoded into its fields as it is read)."""
    t = time.perf_counter()
    count = sum(1 for _ in read_ros2_messages(str(path), topics=["/joint_states"]))
    return count / (time.perf_counter() - t)


def velcontact_rate(binary: Path, log: Path, robot: Path, out: Path, n: int) -> float:
    """Messages per second of the whole command, wall clock, process start
    to exit (the model and surface set up once per run included)."""
    t = time.perf_counter()
    r = subprocess.run(
        [binary, "localize", log, "--urdf", robot, "--link", f"l{JOINTS}", "--spacing", "0.0029", "--csv", out],
        capture_output=True,
        text=True,
    )
    dt = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"velcontact localize failed ({r.returncode}): {r.stderr}")
    with open(out) as f:
        rows = sum(1 for _ in f) - 1
    if rows != n:
        raise SystemExit(f"{out}: {rows} rows, expected {n}")
    return n / dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=8, help="interleaved rounds (default 8)")
    ap.add_argument("--messages", type=int, default=100_000, help="messages in velcontact's log (default 100,000)")
    ap.add_argument("--python-messages", type=int, default=20_000, help="messages in the Python readers' log")
    args = ap.parse_args()
    if args.rounds < 1 or args.messages < 1 or args.python_messages < 1:
        raise SystemExit("--rounds, --messages and --python-messages must be positive")
    subprocess.run(["cargo", "build", "-q", "--release", "-p", "velcontact-cli"], cwd=ROOT, check=True)
    binary = ROOT / "target" / "release" / "velcontact"
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        robot, big, small, out = d / "chain.urdf", d / "big.mcap", d / "small.mcap", d / "out.csv"
        robot.write_text(urdf())
        write_log(big, args.messages)
        write_log(small, args.python_messages)
        print(f"{'round':>5} {'python msg/s':>13} {'velcontact msg/s':>17} {'ratio':>7} {'at reference':>13}")
        theirs, ours = interleaved(
            args.rounds,
            lambda: python_rate(small),
            lambda: velcontact_rate(binary, big, robot, out, args.messages),
        )
        ratios = [vc / py for py, vc in zip(theirs, ours)]
        scaled = [r * REFERENCE_RATE for r in ratios]
        for k, (py, vc) in enumerate(zip(theirs, ours)):
            print(f"{k:>5} {py:>13,.0f} {vc:>17,.0f} {vc / py:>6.1f}x {scaled[k]:>13,.0f}")
        print(
            f"median: velcontact {statistics.median(ours):,.0f} msg/s, "
            f"{statistics.median(ratios):.1f}x the Python readers, "
            f"{statistics.median(scaled):,.0f} msg/s at their reference speed "
            f"({REFERENCE_RATE:,.0f} msg/s)"
        )
        print(
            "(the goal, 250,000 msg/s on two cores, is for the pipeline that "
            "`cargo bench --bench cli` times in memory; this adds reading the file, "
            "writing the CSV to disk, and the process's start and exit)"
        )


if __name__ == "__main__":
    main()
