"""Files read through ``spot.load_image`` and located through Python are
bit-identical to ``spot detect`` on the same files.

The files are the real camera frames of ``../shared/data/real`` beside the
repository (the first of each folder, where that folder exists; the data are
never packaged into the wheel) and, always, simulated frames written to disk
here: an 8-bit PNG and a 12-bit (16-bit container) TIFF."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

import spot

# The repository root is three levels up (crates/spot-py/tests/).
REAL = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real"
EXTENSIONS = (".png", ".pgm", ".bmp", ".tif", ".tiff")


def first_images():
    if not REAL.is_dir():
        return []
    out = []
    for d in sorted(p for p in REAL.iterdir() if p.is_dir()):
        files = sorted(f for f in d.iterdir() if f.suffix.lower() in EXTENSIONS)
        if files:
            out.append(files[0])
    return out


IMAGES = first_images()


def same(a: float, b) -> bool:
    if b is None:
        return not math.isfinite(a)
    return np.float64(a).tobytes() == np.float64(b).tobytes()


# Simulated files, always present: (id, scenario, parameters, file name).
SIMULATED = [
    ("sim-u8-png", "paper2-snr", {"snr_db": 20.0}, "frame.png"),
    ("sim-u12-tiff", "paper2-small", {"bits": 12}, "frame.tiff"),
]


def simulated_file(directory: Path, scenario: str, params: dict, name: str) -> Path:
    frames, _ = spot.simulate(scenario, seed=9, frames=1, **params)
    path = directory / name
    spot.save_image(frames[0], path)
    return path


# Without the real data, one placeholder case is skipped visibly (or fails
# under SPOT_REQUIRE_REAL_DATA=1, as in CI): never a silent pass.
MISSING = "real data missing"
REAL_CASES = [(p.parent.name, p) for p in IMAGES] or [("real-data", MISSING)]
SOURCES = REAL_CASES + [(s[0], s[1:]) for s in SIMULATED]


def real_data_missing() -> None:
    """Skips the calling test, or fails it when ``SPOT_REQUIRE_REAL_DATA=1``."""
    reason = f"real-data folder {REAL} not found (or holds no image)"
    if os.environ.get("SPOT_REQUIRE_REAL_DATA", "") not in ("", "0"):
        pytest.fail(f"{reason}, and SPOT_REQUIRE_REAL_DATA=1 requires it")
    pytest.skip(reason)


@pytest.mark.parametrize("method", ["gauss", "centroid"])
@pytest.mark.parametrize("source", [s[1] for s in SOURCES], ids=[s[0] for s in SOURCES])
def test_files_match_the_cli_bit_for_bit(detect_cli, tmp_path, source, method):
    if source == MISSING:
        real_data_missing()
    if isinstance(source, Path):
        path = source
    else:
        files = tmp_path / "sim"
        files.mkdir()
        path = simulated_file(files, *source)
    image = spot.load_image(path)
    assert image.ndim == 2 and image.dtype in (np.uint8, np.uint16)
    d = tmp_path / "in"
    d.mkdir()
    (d / path.name).symlink_to(path)
    cli = detect_cli(d, "-m", method)
    assert len(cli) == 1
    ours = spot.detect(image, method)
    cs = cli[0]["spots"]
    assert len(cs) > 0, f"{path.name}: the CLI found no spot to compare"
    assert len(ours) == len(cs), f"{path.name}: {len(ours)} spots in Python, {len(cs)} from the CLI"
    for row, c in zip(ours, cs):
        for k in ("x", "y", "radius", "peak", "flux", "sigma_x", "sigma_y"):
            assert same(row[k], c[k]), (path.name, k)
        assert int(row["flags"]) == c["flags"]
