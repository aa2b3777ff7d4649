"""Shared fixtures of the Python wheel's tests.

The tests run against the installed wheel (``scripts/test-python.sh`` installs
it into a fresh venv and runs pytest from there). The bit-identity tests also
need the ``spot`` CLI: ``$SPOT_CLI``, or ``target/debug/spot`` /
``target/release/spot`` of this repository; they fail with a message when it is
absent.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import spot

REPO = Path(__file__).resolve().parents[3]


_MEASUREMENTS: list = []


def pytest_report_header(config):
    return f"spot {spot.__version__} from {Path(spot.__file__).parent}; numpy {np.__version__}"


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def cli() -> Path:
    """Path of the ``spot`` binary the bit-identity tests compare against."""
    candidates = [os.environ.get("SPOT_CLI")] + [str(REPO / "target" / p / "spot") for p in ("debug", "release")]
    for c in candidates:
        if c and Path(c).is_file() and os.access(c, os.X_OK):
            return Path(c)
    on_path = shutil.which("spot")
    if on_path:
        return Path(on_path)
    pytest.fail("the `spot` CLI was not found: set SPOT_CLI or run `cargo build -p spot-cli` (scripts/test-python.sh does)")


def run_cli(cli: Path, *args: str) -> subprocess.CompletedProcess:
    p = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True)
    assert p.returncode == 0, f"spot {' '.join(map(str, args))} failed ({p.returncode}):\n{p.stderr}"
    return p


@pytest.fixture(scope="session")
def run():
    return run_cli


@pytest.fixture(scope="session")
def detect_cli(cli, tmp_path_factory):
    """``detect_cli(dir, "-m", "gauss", ...)`` → the JSON frames ``spot detect`` writes."""
    counter = [0]

    def go(directory: Path, *args: str) -> list:
        counter[0] += 1
        out = tmp_path_factory.mktemp("cli-out") / f"r{counter[0]}.json"
        run_cli(cli, "detect", str(directory), "--no-progress", "-o", str(out), *args)
        return json.loads(out.read_text())

    return go


@pytest.fixture(scope="session")
def measure():
    """``measure(text)``: a measured number (timing, accuracy) to report. Printed
    in the terminal summary under "spot measurements" (and so in the summary of
    ``scripts/test-python.sh``), never asserted."""

    def note(text: str) -> None:
        _MEASUREMENTS.append(text.strip())

    return note


def pytest_terminal_summary(terminalreporter):
    if _MEASUREMENTS:
        terminalreporter.section("spot measurements")
        for line in _MEASUREMENTS:
            terminalreporter.write_line(line)
