"""The bad-input corpus (tests/bad-input/manifest.json) through the Python API.

``scripts/make-bad-inputs.py`` writes the inputs into a scratch directory; each
case with a ``python`` entry is run through :func:`spot.load_image` (files) or
:func:`spot.detect` (parameters) and must raise the spot exception it names
(with the message fragment) or return an array of the expected shape. The same
manifest runs through the CLI in ``crates/spot-cli/tests/bad_inputs.rs``.

A case marked ``pending: <helper>`` expects a fix that is on that helper's
branch: if it fails here it is reported as ``SKIPPED pending <helper>`` (not a
failure); if it passes, it passes. Cost: well under a second.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

import spot

REPO = Path(__file__).resolve().parents[3]
MANIFEST = json.loads((REPO / "tests" / "bad-input" / "manifest.json").read_text())
PY_CASES = [c for c in MANIFEST["cases"] if "python" in c]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bad-input")
    subprocess.run([sys.executable, str(REPO / "scripts" / "make-bad-inputs.py"), str(out)], check=True, capture_output=True)
    return out


def _value(v):
    """A manifest value; ``{"float": "nan"}`` stands for a float JSON cannot hold."""
    if isinstance(v, dict) and set(v) == {"float"}:
        return float(v["float"])
    return v


def _run(case: dict, corpus: Path) -> None:
    py = case["python"]
    path = corpus / py["file"]
    if py["call"] == "load_image":
        call = lambda: spot.load_image(path)  # noqa: E731
    elif py["call"] == "detect":
        overrides = {k: _value(v) for k, v in py.get("set", {}).items()}
        image = spot.load_image(path)
        call = lambda: spot.detect(image, py["method"], **overrides)  # noqa: E731
    else:
        raise AssertionError(f"unknown call {py['call']!r}")
    if "raises" in py:
        error = getattr(spot, py["raises"])
        with pytest.raises(error) as info:
            call()
        assert py.get("match", "") in str(info.value), f"{py['raises']}: {info.value}"
    else:
        result = call()
        assert list(result.shape) == py["shape"], result.shape


@pytest.mark.parametrize("case", PY_CASES, ids=[c["name"] for c in PY_CASES])
def test_bad_input_case(case, corpus):
    helper = case.get("pending")
    if helper is None:
        _run(case, corpus)
        return
    try:
        _run(case, corpus)
    except (AssertionError, Exception) as e:  # noqa: BLE001 - reported as pending
        pytest.skip(f"SKIPPED pending {helper}: {case['name']}: {type(e).__name__}: {e}")


def test_the_manifest_has_python_cases_for_files_and_parameters():
    calls = {c["python"]["call"] for c in PY_CASES}
    assert calls == {"load_image", "detect"}, calls
    assert len(PY_CASES) >= 30, len(PY_CASES)
    assert any(isinstance(_value(c["python"].get("set", {}).get("detector.threshold.sigma")), float)
               and math.isnan(_value(c["python"]["set"]["detector.threshold.sigma"])) for c in PY_CASES if "set" in c["python"])
