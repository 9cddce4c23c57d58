"""The ``velcontact`` console script that ``pip install`` gives: the Rust
command run in process, with the binary's outputs and exit codes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ARM = ROOT / "examples" / "arm"
SCRIPT = Path(sys.executable).parent / "velcontact"
ARGS = ["--urdf", str(ARM / "arm.urdf"), "--link", "fore", "--contact-topic", "/contact"]


@pytest.fixture(scope="module")
def binary() -> Path:
    subprocess.run(["cargo", "build", "-q", "-p", "velcontact-cli"], cwd=ROOT, check=True)
    return ROOT / "target" / "debug" / "velcontact"


def test_the_script_is_installed_beside_python() -> None:
    assert SCRIPT.is_file(), f"{SCRIPT}: pip install -e . installs it"
    r = subprocess.run([SCRIPT, "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("velcontact "), r


def test_the_script_gives_the_binarys_csv(binary: Path, tmp_path: Path) -> None:
    a, b = tmp_path / "script.csv", tmp_path / "binary.csv"
    r = subprocess.run([SCRIPT, "localize", ARM / "arm.mcap", *ARGS, "--csv", a], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r2 = subprocess.run([binary, "localize", ARM / "arm.mcap", *ARGS, "--csv", b], capture_output=True, text=True)
    assert r2.returncode == 0, r2.stderr
    assert a.read_bytes() == b.read_bytes()
    assert r.stderr == r2.stderr.replace(str(binary), str(SCRIPT))


def test_exit_codes_and_messages_are_the_binarys(tmp_path: Path) -> None:
    r = subprocess.run([SCRIPT, "localize"], capture_output=True, text=True)
    assert r.returncode == 2 and "required" in r.stderr
    r = subprocess.run([SCRIPT, "localize", tmp_path / "none.mcap", *ARGS], capture_output=True, text=True)
    assert r.returncode == 1 and "none.mcap" in r.stderr
    # The same through python -m, and through main() in this process.
    r = subprocess.run([sys.executable, "-m", "velcontact.cli", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("velcontact "), r
    from velcontact.cli import main

    assert main(["info", str(ARM / "arm.mcap")]) == 0
    assert main(["info"]) == 2
