"""Real camera frames (``../shared/data/real`` beside the repository; skipped
with a message when absent): read through ``spot.load_image``, located through
Python, bit-identical to ``spot detect`` on the same files. The data are never
packaged into the wheel."""

from __future__ import annotations

import math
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


@pytest.mark.skipif(not IMAGES, reason=f"real frames not found at {REAL}: real-data tests skipped")
@pytest.mark.parametrize("method", ["gauss", "centroid"])
@pytest.mark.parametrize("path", IMAGES, ids=[p.parent.name for p in IMAGES])
def test_real_frames_match_the_cli_bit_for_bit(detect_cli, tmp_path, path, method):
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
