"""simulate, Scenario, evaluate, crlb, and the accuracy smoke test."""

from __future__ import annotations

import math

import numpy as np
import pytest

import spot


def test_simulate_returns_a_stack_and_a_truth_table():
    frames, truth = spot.simulate("paper2-small", seed=4, frames=3)
    assert frames.shape == (3, 72, 96) and frames.dtype == np.uint8
    assert truth.dtype == spot.TRUTH_DTYPE and len(truth) == 3 * 12
    assert (np.bincount(truth["frame"]) == 12).all()
    assert (truth["crlb_x"] > 0).all() and np.isfinite(truth["crlb_y"]).all()
    assert set(truth["profile"]) == {"gaussian"}
    wide, _ = spot.simulate("paper2-small", seed=4, frames=1, bits=12)
    assert wide.dtype == np.uint16 and wide.max() <= 4095


def test_simulation_is_seeded_and_lazy():
    a, ta = spot.simulate("paper1-discs", seed=7, frames=4)
    b, tb = spot.simulate("paper1-discs", seed=7, frames=4)
    c, _ = spot.simulate("paper1-discs", seed=8, frames=4)
    assert np.array_equal(a, b) and ta.tobytes() == tb.tobytes() and not np.array_equal(a, c)
    s = spot.Scenario("paper1-discs", seed=7, frames=4)
    assert len(s) == 4 and (s.width, s.height) == (192, 192)
    f2, t2 = s.frame(2)
    assert np.array_equal(f2, a[2]) and (t2["frame"] == 2).all()
    st, tt = s.frames(1, 3)
    assert np.array_equal(st, a[1:3]) and len(tt) == 18
    assert [int(t["frame"][0]) for _, t in s] == [0, 1, 2, 3]
    assert s.params["seed"] == 7 and s.sensor["full_scale"] == 255
    with pytest.raises(IndexError):
        s.frame(4)
    assert "paper1-discs" in repr(s)


def test_scenario_parameters_and_errors():
    frames, truth = spot.simulate("paper2-snr", seed=1, frames=2, snr_db=25.0, static_position=True)
    assert np.array_equal(truth["x"][0:1], truth["x"][1:2])
    assert spot.SCENARIOS[0] == "paper1-discs" and "led-target" in spot.SCENARIOS
    with pytest.raises(spot.UnknownScenarioError) as e:
        spot.simulate("paper3")
    assert "paper2-snr" in e.value.valid
    with pytest.raises(spot.UnknownParameterError, match="snr_db"):
        spot.simulate("paper2-snr", snr=20)
    with pytest.raises(spot.InvalidParameterError, match="frames"):
        spot.simulate("paper2-snr", frames=0)
    with pytest.raises(spot.InvalidParameterError):
        spot.simulate("paper1-discs", diameter=float("nan"))
    with pytest.raises(spot.InvalidParameterError):
        spot.simulate("paper1-discs", noise="loud")
    f, t = spot.simulate("paper1-discs", frames=1, noise="high", diameter=9.0)
    assert np.all(np.abs(t["diameter"] - 9.0) == 0)


def test_accuracy_smoke_rmse_over_crlb_with_the_python_api_only(measure):
    """Gaussian spots (σ = 2 px, paper 2's SNR set-up at 20 dB) at random
    sub-pixel positions: the Gaussian fit reaches the Cramér–Rao bound within
    15 % (the Rust baseline tests' margin), the centroid does not."""
    frames, truth = spot.simulate("paper2-snr", seed=2024, frames=300, snr_db=20.0)
    assert len(np.unique(np.round(truth["x"] % 1, 3))) > 250  # positions really are random sub-pixel
    results = {m: spot.detect(list(frames), m) for m in ("gauss", "centroid", "fpga")}
    ev = {m: spot.evaluate(truth, r, gate=2.0) for m, r in results.items()}
    for m, e in ev.items():
        s = e.errors
        measure(
            f"{m:9s} n={s.n} bias x {s.x.bias:+.4f} y {s.y.bias:+.4f}  std x {s.x.std:.4f} y {s.y.std:.4f}  "
            f"rmse x {s.x.rmse:.4f} y {s.y.rmse:.4f}  crlb {s.crlb_x:.4f}/{s.crlb_y:.4f}  "
            f"rmse/crlb x {s.ratio_x:.3f} y {s.ratio_y:.3f} r {s.ratio:.3f}  recall {e.recall:.3f}"
        )
    g = ev["gauss"]
    assert g.recall == 1.0 and g.precision == 1.0
    assert g.errors.ratio_x < 1.15 and g.errors.ratio_y < 1.15, str(g)
    assert abs(g.errors.x.bias) < 3 * g.errors.x.std / math.sqrt(g.errors.n) + 1e-3
    # rmse² = bias² + std² holds in what Python receives
    for s in (g.errors.x, g.errors.y):
        assert abs(s.rmse**2 - (s.bias**2 + s.std**2)) < 1e-12
    assert ev["centroid"].errors.ratio > g.errors.ratio


def test_evaluate_counts_matches_and_gates():
    truth = np.zeros(3, dtype=[("frame", "<i8"), ("id", "<u4"), ("x", "<f8"), ("y", "<f8"), ("crlb_x", "<f8"), ("crlb_y", "<f8")])
    truth[:] = [(0, 0, 10.0, 10.0, 0.1, 0.1), (0, 1, 30.0, 10.0, 0.1, 0.1), (1, 0, 10.0, 10.0, 0.1, 0.1)]
    found = np.zeros(3, dtype=spot.SPOT_DTYPE)
    found["frame"] = [0, 1, 1]
    found["x"] = [10.1, 9.9, 60.0]
    found["y"] = [10.0, 10.0, 10.0]
    ev = spot.evaluate(truth, found, gate=1.0)
    # the numbers of the core's own unit test (eval::metrics::tests::evaluate_counts_and_errors)
    assert ev.n_matched == 2 and abs(ev.recall - 2 / 3) < 1e-15 and abs(ev.precision - 2 / 3) < 1e-15
    assert abs(ev.errors.x.bias) < 1e-12 and abs(ev.errors.ratio_x - 1.0) < 1e-9
    assert abs(ev.repeatability_eq34 - 0.05) < 1e-12
    assert "recall" in str(ev) and ev.to_dict()["errors"]["x"]["rmse"] == ev.errors.x.rmse
    # a list of per-frame tables works the same
    per_frame = [found[found["frame"] == 0], found[found["frame"] == 1]]
    assert spot.evaluate(truth, per_frame, gate=1.0) == ev
    # no crlb columns → NaN bound
    assert math.isnan(spot.evaluate(truth[["frame", "x", "y"]], found, gate=1.0).errors.crlb_x)
    # nothing found
    none = spot.evaluate(truth, found[:0])
    assert none.n_matched == 0 and none.recall == 0.0


def test_evaluate_error_paths():
    t = np.zeros(1, dtype=spot.TRUTH_DTYPE)
    for gate in (0, -1, float("nan"), float("inf")):
        with pytest.raises(spot.InvalidParameterError, match="gate"):
            spot.evaluate(t, t, gate=gate)
    with pytest.raises(TypeError, match="structured"):
        spot.evaluate(np.zeros(3), t)
    with pytest.raises(spot.ShapeError, match="frame"):
        spot.evaluate(np.zeros(1, dtype=[("x", "f8"), ("y", "f8")]), t)
    bad = t.copy()
    bad["frame"] = -1
    with pytest.raises(spot.InvalidParameterError, match="frame"):
        spot.evaluate(bad, t)


def test_crlb_of_a_gaussian_matches_the_cores_doc_example():
    # spot_core::eval::crlb docs: σ = 2 px, A = 100, additive noise 5 DN → σx ≈ 0.815·s/A
    b = spot.crlb(20.3, 19.8, 100.0, sigma=2.0, noise=5.0, full_scale=65535, background=1000.0)
    assert abs(b.sigma_x / (5.0 / 100.0) - 0.815) < 0.005
    assert b.params == ("x", "y", "amplitude", "background", "width")
    assert b.fisher.shape == (5, 5) and np.allclose(b.fisher, b.fisher.T)
    assert np.allclose(np.sqrt(b.covariance[0, 0]), b.sigma_x)
    assert b.pixels > 100
    # fixing the nuisance parameters can only lower the bound
    fixed = spot.crlb(20.3, 19.8, 100.0, sigma=2.0, noise=5.0, full_scale=65535, background=1000.0,
                      free_amplitude=False, free_background=False, free_width=False)
    assert fixed.sigma_x < b.sigma_x and fixed.params == ("x", "y")
    # a 6×6 window (paper 2's ROI) raises it
    w = spot.crlb(20.3, 19.8, 100.0, sigma=2.0, noise=5.0, full_scale=65535, background=1000.0, window=(17, 17, 6, 6))
    assert w.sigma_x > b.sigma_x and w.pixels == 36


def test_crlb_equals_the_simulators_truth_columns():
    # paper2-snr: σ = 2, A = 90, B = 82, additive noise s with 20·log10(A/s) = 20 dB, 32×32 frame
    _, truth = spot.simulate("paper2-snr", seed=5, frames=1, snr_db=20.0)
    t = truth[0]
    s = 90.0 / 10 ** (20.0 / 20)
    b = spot.crlb(t["x"], t["y"], t["amplitude"], sigma=float(t["sigma"]), noise=s, full_scale=255, background=82.0, frame=(32, 32))
    assert abs(b.sigma_x - t["crlb_x"]) <= 1e-12 * t["crlb_x"] and abs(b.sigma_y - t["crlb_y"]) <= 1e-12 * t["crlb_y"]


def test_crlb_other_profiles_and_errors():
    disc = spot.crlb(40.2, 40.7, 500.0, diameter=12.0, edge_sigma=0.6)
    assert 0 < disc.sigma_x < 0.1
    ell = spot.crlb(20.0, 20.0, 200.0, sigma_x=1.5, sigma_y=2.5, theta=0.3, bits=12)
    assert ell.sigma_x > 0
    outside = spot.crlb(20.0, 20.0, 100.0, sigma=1.0, window=(100, 100, 6, 6))
    assert math.isinf(outside.sigma_x) or outside.covariance is None
    with pytest.raises(spot.InvalidParameterError, match="exactly one"):
        spot.crlb(1, 1, 1)
    with pytest.raises(spot.InvalidParameterError):
        spot.crlb(1, 1, 100, sigma=float("nan"))
    with pytest.raises(spot.InvalidParameterError):
        spot.crlb(1, 1, 100, sigma=-1.0)
    with pytest.raises(spot.InvalidParameterError, match="bits"):
        spot.crlb(1, 1, 100, sigma=1.0, bits=17)
    with pytest.raises(spot.UnknownParameterError):
        spot.crlb(1, 1, 100, sigma=1.0, sensor={"gian": 1.0})
    with pytest.raises(spot.RectOutOfBoundsError):
        spot.crlb(5, 5, 100, sigma=1.0, window=(30, 30, 6, 6), frame=(32, 32))
