"""spot.fpga: the fixed-point model, the audit, the cycle report, golden vectors."""

from __future__ import annotations

import numpy as np
import pytest

import spot
import spot.fpga as fpga

VECTORS = ["single_default.txt", "single_paper.txt", "single_default_u16.txt", "sequence_default.txt"]


@pytest.fixture(scope="module")
def vectors_dir(repo):
    d = repo / "tests" / "vectors" / "fpga"
    # Part of the repository: run the tests from a checkout.
    assert d.is_dir(), f"golden vectors not found at {d}"
    return d


@pytest.mark.parametrize("name", VECTORS)
def test_committed_golden_vectors_are_reproduced_exactly(vectors_dir, name):
    """The fixed-point model run from Python on the inputs stored in each
    committed file produces the identical text (the Rust integration test
    `fpga_vectors` checks the same files)."""
    text = (vectors_dir / name).read_text()
    vs = fpga.read_vectors(vectors_dir / name)
    assert vs.frames and vs.storage in (8, 16) and vs.lanes == 8
    assert all(f.dtype == (np.uint8 if vs.storage == 8 else np.uint16) for f in vs.frames)
    produced = fpga.record_vectors(list(vs.frames), vs.preset, sequence=vs.sequence)
    assert produced == text, f"{name}: the vectors produced from Python differ from the committed file"
    ok, msg = fpga.replay_vectors(vectors_dir / name)
    assert ok, msg
    # the reported spots are the fixed-point outputs detect gives for single frames
    if not vs.sequence:
        for f, summary in zip(vs.frames, vs.summary):
            s = spot.detect(f, "fpga-fixed", fpga.vector_preset(vs.preset))
            assert list(s["x"] * 2**fpga.POSITION_FRAC_BITS) == list(summary["spots"]["x_q"])
            assert list(s["y"] * 2**fpga.POSITION_FRAC_BITS) == list(summary["spots"]["y_q"])


def test_vectors_write_read_and_detect_a_changed_file(tmp_path):
    frames, _ = spot.simulate("paper2-small", seed=2, frames=2, width=48, height=24)
    p = tmp_path / "v.txt"
    text = fpga.write_vectors(p, frames, "default", sequence=True)
    assert p.read_text() == text and text.startswith("spot-fpga-vectors 2")
    vs = fpga.read_vectors(p)
    assert vs.sequence and len(vs.frames) == 2 and np.array_equal(vs.frames[1], frames[1])
    assert fpga.replay_vectors(vs) == (True, fpga.replay_vectors(p)[1])
    lines = text.splitlines()
    i = next(k for k, l in enumerate(lines) if l.startswith("out "))
    parts = lines[i].split()
    parts[2] = str(int(parts[2]) + 1)
    lines[i] = " ".join(parts)
    ok, msg = fpga.replay_vectors("\n".join(lines) + "\n")
    assert not ok and "line" in msg and "out" in msg
    with pytest.raises(spot.ParseError) as e:
        fpga.read_vectors("spot-fpga-vectors 2\nbogus 1 2\n")
    assert e.value.line == 2
    with pytest.raises(spot.ParseError, match="preset"):
        fpga.record_vectors(frames, "nonsense")


def test_model_locate_process_audit_and_predictions():
    frames, truth = spot.simulate("paper2-small", seed=6, frames=5)
    m = fpga.Model()
    assert m.method == "fpga-fixed"
    s = m.locate(frames[0])
    assert len(s) == 12 and (s["method"] == "fpga-fixed").all()
    # positions are multiples of 2^-10 px
    q = s["x"] * 2**fpga.POSITION_FRAC_BITS
    assert np.array_equal(q, np.round(q))
    assert s.tobytes() == spot.detect(frames[0], "fpga-fixed").tobytes()
    rep = m.audit()
    assert rep.overflows == 0 and len(rep.rows) > 10
    assert all(r["headroom_bits"] >= 0 for r in rep.rows if r["events"] > 0)
    assert "signal" in str(rep) and rep.row(rep.rows[0]["signal"]) is rep.rows[0]
    with pytest.raises(KeyError):
        rep.row("nope")
    m.clear_audit()
    assert all(r["events"] == 0 for r in m.audit().rows)
    # sequence API: stable ids, predictions
    seq = [m.process(f) for f in frames]
    assert [int(x["frame"][0]) for x in seq] == [0, 1, 2, 3, 4]
    assert len(m.predictions()) == 12
    st = m.stats()
    assert st["tracks"] == 12 and st["fits"] >= 12
    assert np.isfinite(seq[-1]["predicted_x"]).all()
    m.reset()
    assert m.predictions() == []


def test_reference_model_and_run_helpers():
    frames, truth = spot.simulate("paper2-small", seed=6, frames=3)
    ref = fpga.Model(fixed=False)
    assert ref.method == "fpga"
    with pytest.raises(spot.InvalidParameterError, match="fpga-fixed"):
        ref.audit()
    out, audit = fpga.run(frames)
    assert len(out) == 3 and audit.overflows == 0 and [int(o["frame"][0]) for o in out] == [0, 1, 2]
    out_ref, none = fpga.run(frames, fixed=False)
    assert none is None
    # fixed point and f64 reference agree to the fixed-point resolution and fit tolerance
    for a, b in zip(out, out_ref):
        assert len(a) == len(b)
        assert np.abs(a["x"] - b["x"]).max() < 0.02 and np.abs(a["y"] - b["y"]).max() < 0.02
    assert fpga.audit(frames, fpga.vector_preset("paper")).overflows == 0


def test_strict_overflow_is_a_parameter():
    p = spot.FpgaFixedParams(strict_overflow=True)
    m = fpga.Model(p)
    frames, _ = spot.simulate("paper2-small", seed=1, frames=1)
    assert len(m.locate(frames[0])) == 12  # nothing overflows on a normal scene


def test_cycle_report_reproduces_paper2_eq20():
    r = fpga.cycle_report(2432, 2048)
    # eq. (20): 2432·2048 / (100 MHz · 8) = 6.23 ms (spot_core::fpga::cycles docs)
    assert abs(r.stream_bound_ms - 2432 * 2048 / (100e6 * 8) * 1e3) < 1e-9
    assert round(r.stream_bound_ms, 2) == 6.23 and int(r.stream_bound_fps) == 160
    assert r.clock_hz == 100e6 and r.lanes == 8
    assert r.fit["total_clocks"] == r.fit["samples_clocks"] + r.fit["sigma_clocks"] + r.fit["passes"] * r.fit["per_pass_clocks"]
    assert not r.fit_limited and r.fps <= r.stream_bound_fps + 1e-9
    assert "eq. (20)" in str(r)
    slow = fpga.cycle_report(2432, 2048, spots=100000)
    assert slow.fit_limited and slow.fps < r.fps
    faster = fpga.cycle_report(2432, 2048, clock_hz=200e6)
    assert abs(faster.stream_bound_ms - r.stream_bound_ms / 2) < 1e-12
    assert fpga.CYCLE_DEFAULTS["lanes"] == 8
    with pytest.raises(spot.UnknownParameterError):
        fpga.cycle_report(100, 100, clock=1)
    with pytest.raises(spot.InvalidParameterError):
        fpga.cycle_report(100, 100, clock_hz=0.0)
    with pytest.raises(spot.EmptyImageError):
        fpga.cycle_report(0, 100)
