"""Results through Python are bit-identical to the Rust core as the `spot` CLI
runs it, for every method, on the same frames.

The CLI writes the frames (`spot simulate`, PNG) and detects on the files
(`spot detect --out r.json`; serde writes each f64 in its shortest round-trip
form, so `json.loads` gives back the very bits). Python simulates the same
scenario itself, checks its frames equal the files pixel for pixel, and detects
on its own arrays. Every field of every spot must be equal bit for bit.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

import spot


def same(py_value: float, cli_value) -> bool:
    """Bit equality; serde writes non-finite floats as null."""
    if cli_value is None:
        return not math.isfinite(py_value)
    return np.float64(py_value).tobytes() == np.float64(cli_value).tobytes()


def assert_identical(py_spots: np.ndarray, cli_frame: dict, label: str) -> None:
    cs = cli_frame["spots"]
    assert len(py_spots) == len(cs), f"{label}: {len(py_spots)} spots in Python, {len(cs)} from the CLI"
    for row, c in zip(py_spots, cs):
        for k in ("x", "y", "radius", "peak", "flux", "sigma_x", "sigma_y"):
            assert same(row[k], c[k]), f"{label} spot {c['id']} {k}: python {row[k]!r} cli {c[k]!r}"
        for k, sub in (("predicted", "predicted_"), ("filtered", "filtered_")):
            p = c[k] or {"x": None, "y": None}
            assert same(row[sub + "x"], p["x"]) and same(row[sub + "y"], p["y"]), f"{label} {k}"
        assert int(row["id"]) == c["id"]
        assert int(row["flags"]) == c["flags"], f"{label} flags"
        assert str(row["method"]) == c["method"]


def simulate_both(run, cli, tmp_path: Path, scenario: str, seed: int, frames: int, cli_args=(), **py_params):
    d = tmp_path / scenario
    run(cli, "simulate", scenario, "--out", str(d), "--seed", str(seed), "--frames", str(frames), *cli_args)
    stack, truth = spot.simulate(scenario, seed=seed, frames=frames, **py_params)
    files = sorted(d.glob("frame_*.png"))
    assert len(files) == frames
    for i, f in enumerate(files):
        loaded = spot.load_image(f)
        assert loaded.dtype == stack.dtype and np.array_equal(loaded, stack[i]), f"{scenario} frame {i} differs from {f.name}"
    return d, stack, truth


# (method, scenario, seed, frames, simulate CLI args, simulate Python params)
CASES = [
    ("adaptive", "paper1-discs", 11, 3, (), {}),
    ("zernike", "paper1-discs", 12, 3, (), {}),
    ("gauss", "paper2-small", 5, 3, (), {}),
    ("centroid", "paper2-small", 6, 3, (), {}),
    ("fpga", "paper2-small", 7, 3, (), {}),
    ("fpga-fixed", "paper2-small", 8, 3, (), {}),
]


@pytest.mark.parametrize("method,scenario,seed,n,cli_args,py_params", CASES, ids=[c[0] for c in CASES])
def test_every_method_matches_the_cli_bit_for_bit(run, cli, detect_cli, tmp_path, method, scenario, seed, n, cli_args, py_params):
    d, stack, _ = simulate_both(run, cli, tmp_path, scenario, seed, n, cli_args, **py_params)
    cli_frames = detect_cli(d, "-m", method)
    assert len(cli_frames) == n
    total = 0
    for i in range(n):
        py_spots = spot.detect(stack[i], method)
        assert_identical(py_spots, cli_frames[i], f"{method} frame {i}")
        total += len(py_spots)
    assert total >= n, f"{method} found too few spots to compare ({total})"
    # The parallel list path gives the same tables.
    for i, s in enumerate(spot.detect(list(stack), method)):
        assert_identical(s, cli_frames[i], f"{method} list frame {i}")
        assert (s["frame"] == i).all()


PRESET_CASES = [
    # 16-bit frames (12-bit data), saturation set to the 12-bit full scale.
    ("gauss", "paper2-small", ("--bits", "12"), {"bits": 12}, ("--saturation", "4095"), {"saturation": 4095}, None),
    ("fpga-fixed", "paper2-small", ("--bits", "12"), {"bits": 12}, ("--saturation", "4095"), {"saturation": 4095}, None),
    ("adaptive", "paper1-discs", ("--bits", "12"), {"bits": 12}, ("--saturation", "4095"), {"saturation": 4095}, None),
    # The paper-as-printed presets.
    ("adaptive", "paper1-discs", (), {}, ("--paper-exact",), {}, "paper"),
    ("zernike", "paper1-discs", (), {}, ("--paper-exact",), {}, "paper"),
    ("fpga", "paper2-small", (), {}, ("--paper-exact",), {}, "paper"),
    ("fpga-fixed", "paper2-small", (), {}, ("--paper-exact",), {}, "paper"),
    # Dotted overrides: `--set` on the CLI, keywords in Python.
    ("centroid", "paper2-small", (), {}, ("--set", "detector.threshold.sigma=4.5"), {"detector__threshold__sigma": 4.5}, None),
    ("gauss", "paper2-small", (), {}, ("--set", "model=elliptical", "--set", "max_iterations=40"), {"model": "elliptical", "max_iterations": 40}, None),
]


@pytest.mark.parametrize("method,scenario,sim_cli,sim_py,det_cli,det_py,preset", PRESET_CASES)
def test_presets_bit_depths_and_overrides_match_the_cli(run, cli, detect_cli, tmp_path, method, scenario, sim_cli, sim_py, det_cli, det_py, preset):
    d, stack, _ = simulate_both(run, cli, tmp_path, scenario, 21, 2, sim_cli, **sim_py)
    if sim_py.get("bits", 8) > 8:
        assert stack.dtype == np.uint16
    cli_frames = detect_cli(d, "-m", method, *det_cli)
    params = spot.params_class(method).paper_exact() if preset == "paper" else None
    for i in range(len(stack)):
        assert_identical(spot.detect(stack[i], method, params, **det_py), cli_frames[i], f"{method} {det_cli} frame {i}")


def test_params_json_round_trips_through_the_cli(run, cli, detect_cli, tmp_path):
    """A parameter object written by Python (`to_json`) is read by
    `spot detect --params` and gives the same results."""
    d, stack, _ = simulate_both(run, cli, tmp_path, "paper1-discs", 4, 2)
    p = spot.AdaptiveParams(canny={"high_factor": 1.7}, regions={"min_area": 6}, covariance_inflation=1.25)
    f = tmp_path / "p.json"
    f.write_text(p.to_json())
    cli_frames = detect_cli(d, "-m", "adaptive", "--params", str(f))
    for i in range(len(stack)):
        assert_identical(spot.detect(stack[i], params=p), cli_frames[i], f"adaptive --params frame {i}")
    # and `spot params` output reads back as the defaults
    text = run(cli, "params", "zernike", "--paper-exact").stdout
    assert spot.ZernikeParams.from_json(text) == spot.ZernikeParams.paper_exact()


def test_truth_matches_the_cli_truth_csv(run, cli, tmp_path):
    d, _, truth = simulate_both(run, cli, tmp_path, "paper2-snr", 3, 4, ("--snr", "17.5"), snr_db=17.5)
    with open(d / "truth.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(truth)
    for r, t in zip(rows, truth):
        for k in ("x", "y", "amplitude", "sigma", "diameter", "edge_sigma", "flux", "crlb_x", "crlb_y"):
            a, b = float(r[k]), float(t[k])
            assert (math.isnan(a) and math.isnan(b)) or np.float64(a).tobytes() == np.float64(b).tobytes(), k
        assert int(r["frame"]) == t["frame"] and int(r["id"]) == t["id"]
        assert r["profile"] == t["profile"] and (r["saturated"] == "true") == bool(t["saturated"])
    # read_truth parses the same file to the same table
    back = spot.read_truth(d / "truth.csv")
    assert back.dtype == spot.TRUTH_DTYPE
    for k in ("x", "y", "crlb_x"):
        assert np.array_equal(back[k], truth[k])


def test_evaluate_matches_spot_eval(run, cli, tmp_path):
    d, stack, truth = simulate_both(run, cli, tmp_path, "paper2-snr", 9, 30)
    res = tmp_path / "r.csv"
    run(cli, "detect", str(d), "--no-progress", "-m", "gauss", "-o", str(res))
    import json

    cli_eval = json.loads(run(cli, "eval", "--truth", str(d / "truth.csv"), "--results", str(res), "--json").stdout)[0]["evaluation"]
    ev = spot.evaluate(truth, spot.detect(list(stack), "gauss"), gate=2.0)
    assert ev.n_truth == cli_eval["n_truth"] and ev.n_found == cli_eval["n_found"] and ev.n_matched == cli_eval["n_matched"]
    e, c = ev.errors, cli_eval["errors"]
    for k in ("rmse_r", "crlb_x", "crlb_y", "paper1_eq32"):
        assert same(getattr(e, k), c[k]), k
    for axis in ("x", "y"):
        for k in ("bias", "std", "rmse"):
            assert same(getattr(getattr(e, axis), k), c[axis][k]), (axis, k)
    assert same(ev.recall, cli_eval["recall"]) and same(ev.repeatability_eq34, cli_eval["repeatability_eq34"])


def test_cycle_report_has_the_cli_json_schema(run, cli):
    """`spot fpga report --json` and `spot.fpga.cycle_report` are one struct
    (spot_core::fpga::cycles::CycleReport): the same keys, units and values."""
    import dataclasses
    import json

    from spot import fpga

    out = run(cli, "fpga", "report", "--width", "1024", "--height", "1000", "--clock-mhz", "200", "--lanes", "4", "--json").stdout
    cli_report = json.loads(out)
    py_report = dataclasses.asdict(fpga.cycle_report(1024, 1000, clock_hz=200e6, lanes=4))
    py_report.pop("text")
    assert list(py_report) == list(cli_report)
    assert py_report["fit"] == cli_report["fit"]
    for k, v in cli_report.items():
        if isinstance(v, float):
            assert same(py_report[k], v), k
        else:
            assert py_report[k] == v, k
