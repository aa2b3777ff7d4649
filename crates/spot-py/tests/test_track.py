"""The tracker: stable ids, the predicted ROI, same-frame re-acquisition, the
FPGA path's α-β tracker, parameters, errors, and bit-identity with
``spot detect --track``."""

from __future__ import annotations

import math
import pickle
import threading

import numpy as np
import pytest

import spot


def discs(w: int, h: int, centres, radius: float = 5.0, edge: float = 0.8, amp: float = 400.0, bg: float = 10.0) -> np.ndarray:
    """Over-exposed blurred discs (a tanh edge), clipped to 8 bits, truncated
    like the core's doc example (``(10 + Σ disc).min(255) as u8``)."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    img = np.full((h, w), bg)
    for cx, cy in centres:
        r = np.hypot(x - cx, y - cy)
        img += amp * 0.5 * (1.0 + np.tanh((radius - r) / edge))
    return np.minimum(img, 255.0).astype(np.uint8)


# Two LEDs moving right by 3 px per frame, then jumping 151 px, beyond the
# predicted box (paper 1's Δ = 100 px around the last positions).
PAIR = [(60.3, 40.2), (90.7, 70.6)]


def pair_frame(dx: float) -> np.ndarray:
    return discs(320, 120, [(cx + dx, cy) for cx, cy in PAIR])


BASE = [(40.4, 30.2), (75.8, 31.1), (41.3, 66.7), (76.6, 65.9)]


def rigid_sequence(n: int = 8, jump_at: int = 5, jump: float = 150.0) -> np.ndarray:
    """Four LEDs of a rigid target moving 2.5 px right and 1.5 px down per
    frame, with one unexpected jump beyond the predicted box, 8-bit."""
    out = []
    for k in range(n):
        dx = 2.5 * k + (jump if k >= jump_at else 0.0)
        dy = 1.5 * k
        out.append(discs(320, 140, [(x + dx, y + dy) for x, y in BASE], radius=4.5))
    return np.stack(out)


def gauss_sequence(n: int = 8, v: float = 1.0) -> np.ndarray:
    """The same target as unsaturated Gaussian spots (σ = 1.5 px, 150 DN over
    20 DN, seeded noise of 2 DN), moving (v, 0.6 v) px per frame: the FPGA
    path's kind of scene."""
    y, x = np.mgrid[0:140, 0:240].astype(np.float64)
    out = []
    for k in range(n):
        img = np.full(x.shape, 20.0)
        for cx, cy in BASE:
            img += 150.0 * np.exp(-((x - cx - v * k) ** 2 + (y - cy - 0.6 * v * k) ** 2) / (2 * 1.5**2))
        img += np.random.default_rng(k).normal(0.0, 2.0, img.shape)
        out.append(np.clip(np.round(img), 0, 255).astype(np.uint8))
    return np.stack(out)


def test_the_cores_example_stable_ids_roi_and_reacquisition():
    t = spot.Tracker("adaptive")
    assert t.predicted_roi is None and t.frames == 0
    first = t.update(pair_frame(0.0))
    assert first.frame == 0 and first.roi is None and not first.reacquired
    assert first.born == [0, 1] and first.lost == [] and len(first) == 2
    assert t.predicted_roi is not None
    for k in range(1, 4):
        roi = t.predicted_roi
        f = t.update(pair_frame(3.0 * k))
        assert f.roi == roi and not f.reacquired, k
        assert len(f.spots) == 2 and f.born == [] and f.lost == []
        # the ROI searched is inside the frame and holds both discs
        x, y, w, h = f.roi
        assert 0 <= x and 0 <= y and x + w <= 320 and y + h <= 120
        assert ((f.spots["x"] > x) & (f.spots["x"] < x + w)).all()
    # An unexpected jump far outside the predicted box: re-acquired in this
    # frame, same ids, nothing lost or born.
    f = t.update(pair_frame(160.0))
    assert f.reacquired and f.lost == [] and f.born == []
    assert list(f.ids) == [0, 1]
    assert abs(f.spots["x"][0] - 220.3) < 0.05 and abs(f.spots["y"][0] - 40.2) < 0.05
    assert (f.spots["flags"] & spot.Flags.REACQUIRED).any()
    # tracks: both alive, last positions = the measurements
    tr = t.tracks
    assert tr.dtype == spot.TRACK_DTYPE and sorted(tr["id"]) == [0, 1]
    assert np.allclose(np.sort(tr["x"]), np.sort(f.spots["x"]))
    assert t.frames == 5


def test_predictions_and_velocity_follow_the_motion():
    seq = rigid_sequence(jump_at=99)
    res = spot.track(seq, "adaptive")
    ids0 = sorted(res[0].ids)
    assert res[0].born == ids0 and len(ids0) == 4
    for r in res[1:]:
        assert sorted(r.ids) == ids0 and not r.reacquired and r.born == [] and r.lost == []
        assert r.roi is not None
        # each track's own prediction is within 0.5 px of where its spot was found
        # (constant velocity: prediction = last position + last displacement)
        if r.frame >= 2:
            err = np.hypot(r.spots["x"] - r.spots["predicted_x"], r.spots["y"] - r.spots["predicted_y"])
            assert err.max() < 0.5, (r.frame, err)
    t = spot.Tracker("adaptive")
    for f in seq:
        t.update(f)
    assert np.allclose(t.tracks["vx"], 2.5, atol=0.2) and np.allclose(t.tracks["vy"], 1.5, atol=0.2)


def test_rigid_jump_keeps_identities():
    seq = rigid_sequence(jump_at=5)
    res = spot.track(seq, "adaptive")
    before = {int(i): (x, y) for i, x, y in zip(res[4].ids, res[4].spots["x"], res[4].spots["y"])}
    jumped = res[5]
    assert jumped.reacquired and jumped.lost == [] and jumped.born == []
    for i, x, y in zip(jumped.ids, jumped.spots["x"], jumped.spots["y"]):
        bx, by = before[int(i)]
        assert abs(x - bx - 152.5) < 0.2 and abs(y - by - 1.5) < 0.2, (i, x - bx, y - by)


def test_paper_exact_tracker_is_the_bare_predictor():
    p = spot.TrackerParams.paper_exact()
    assert p.reacquire is False and p.cover_predictions is False
    seq = rigid_sequence(jump_at=5, jump=150.0)
    res = spot.track(seq, "adaptive", tracker=p)
    assert not any(r.reacquired for r in res)
    # the default tracker re-acquires the same jump and keeps all four
    res_default = spot.track(seq, "adaptive")
    assert res_default[5].reacquired and len(res_default[5]) == 4
    # the bare predictor's box (Δ = 100 px) misses the spots that jumped out of it
    assert len(res[5]) == 0


def test_all_entry_points_agree_bit_for_bit():
    seq = rigid_sequence()
    a = spot.track(seq, "gauss")                       # 3-D array: one native call
    b = spot.track(list(seq), "gauss")                 # list: one native call
    c = spot.track((f for f in seq), "gauss")          # generator: frame by frame
    t = spot.Tracker("gauss")
    d = [t.update(f) for f in seq]
    for k in range(len(seq)):
        for other in (b, c, d):
            assert a[k].spots.tobytes() == other[k].spots.tobytes(), k
            assert (a[k].roi, a[k].reacquired, a[k].born, a[k].lost) == (other[k].roi, other[k].reacquired, other[k].born, other[k].lost)
        assert (a[k].spots["frame"] == k).all()


def test_reset_and_a_new_frame_size_start_a_new_sequence():
    t = spot.Tracker("centroid")
    seq = rigid_sequence(n=3)
    for f in seq:
        t.update(f)
    assert t.frames == 3
    t.reset()
    assert t.frames == 0 and t.predicted_roi is None and len(t.tracks) == 0
    again = t.update(seq[0])
    assert again.frame == 0 and sorted(again.born) == list(range(len(again)))
    # a frame of another size restarts ids at 0
    t.update(seq[1])
    other = t.update(np.ascontiguousarray(seq[2][:, :200]))
    assert other.roi is None and min(other.born) == 0


def test_fpga_path_uses_its_alpha_beta_tracker():
    seq = gauss_sequence(v=2.5)
    for method in ("fpga", "fpga-fixed"):
        res = spot.track(seq, method)
        assert all(r.roi is None for r in res)  # the stream sees every pixel
        ids0 = sorted(res[0].ids)
        assert len(ids0) == 4
        for r in res[1:]:
            assert sorted(r.ids) == ids0, (method, r.frame)
        last = res[-1].spots
        assert np.isfinite(last["filtered_x"]).all() and np.isfinite(last["predicted_x"]).all()
        assert np.abs(last["filtered_x"] - last["x"]).max() < 1.0
        # the α-β velocity has converged: the prediction leads the filtered
        # position by about one frame's motion (2.5 px in x)
        lead = last["predicted_x"] - res[-2].spots["filtered_x"]
        assert np.abs(lead - 2.5).max() < 0.5, lead


def test_trace_records_the_searched_and_measured_boxes():
    seq = rigid_sequence(n=3)
    res = spot.track(seq, "adaptive", trace=True)
    assert res[0].trace["rois_predicted"].shape == (0, 4)
    r = res[2]
    assert r.trace["rois_predicted"].tolist() == [list(r.roi)]
    assert r.trace["rois_measured"].shape == (1, 4)
    assert r.trace["frame"]["width"] == 320
    assert spot.track(seq, "adaptive")[2].trace is None


def test_tracker_params_mirror_the_core():
    p = spot.TrackerParams()
    assert p.to_dict() == spot.TrackerParams.from_dict(p.to_dict()).to_dict()
    assert p.gate == 4.0 and p.max_missed == 5 and p.reacquire is True and p.roi.expansion == 100.0
    assert "roi.expansion" in p.keys() and "gate" in p.keys()
    q = spot.TrackerParams(gate=6, roi={"expansion": 50})
    assert repr(q) == "TrackerParams(roi={'expansion': 50.0}, gate=6.0)"
    assert pickle.loads(pickle.dumps(q)) == q
    assert q.replace(gate=4) == spot.TrackerParams(roi__expansion=50)
    import inspect

    sig = inspect.signature(spot.TrackerParams)
    assert all(par.kind is inspect.Parameter.KEYWORD_ONLY for n, par in sig.parameters.items() if n != "overrides")
    assert sig.parameters["gate"].default == 4.0
    with pytest.raises(spot.UnknownParameterError, match="gate, max_missed"):
        spot.TrackerParams(gat=3)
    with pytest.raises(spot.UnknownParameterError, match="roi.expansion"):
        spot.TrackerParams(roi={"expansionx": 3})
    with pytest.raises(spot.InvalidParameterError, match="gate"):
        spot.TrackerParams(gate=float("nan"))
    with pytest.raises(spot.InvalidParameterError, match="gate"):
        spot.TrackerParams(gate=-1)
    with pytest.raises(spot.InvalidParameterError):
        spot.TrackerParams(max_missed="many")
    with pytest.raises(TypeError):
        spot.Tracker("adaptive", tracker=3)


def test_tracker_errors():
    with pytest.raises(spot.UnknownMethodError):
        spot.Tracker("nope")
    with pytest.raises(spot.UnknownParameterError):
        spot.Tracker("gauss", max_iteration=3)
    with pytest.raises(spot.UnknownParameterError):
        spot.Tracker("gauss", tracker={"gat": 3})
    t = spot.Tracker("gauss")
    with pytest.raises(spot.DtypeError, match="uint8 or uint16"):
        t.update(np.zeros((20, 20)))
    with pytest.raises(TypeError):
        t.update(np.zeros((20, 20), np.int32))
    with pytest.raises(spot.ShapeError):
        t.update(np.zeros((2, 20, 20), np.uint8))
    with pytest.raises(spot.EmptyImageError):
        t.update(np.zeros((0, 20), np.uint8))
    with pytest.raises(spot.DtypeError):
        t.update("frame")
    with pytest.raises(spot.ShapeError):
        spot.track(np.zeros((2, 2, 20, 20), np.uint8))
    with pytest.raises(spot.DtypeError):
        spot.track(5)
    with pytest.raises(spot.DtypeError, match=r"frames\[1\]"):
        spot.track([np.zeros((20, 20), np.uint8), np.zeros((20, 20))])
    # a spot-free and a 1x1 frame are fine
    assert len(t.update(np.zeros((30, 30), np.uint8))) == 0
    assert len(t.update(np.zeros((1, 1), np.uint16))) == 0


def test_threads_share_one_tracker_safely():
    seq = rigid_sequence(n=4)
    t = spot.Tracker("centroid")
    out, errors = [], []

    def worker():
        try:
            for f in seq:
                out.append(t.update(f))
        except BaseException as e:  # noqa: BLE001
            errors.append(e)

    threads = [threading.Thread(target=worker) for _ in range(3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors and len(out) == 12 and t.frames == 12
    assert sorted(r.frame for r in out) == list(range(12))


def same(py_value: float, cli_value) -> bool:
    if cli_value is None:
        return not math.isfinite(py_value)
    return np.float64(py_value).tobytes() == np.float64(cli_value).tobytes()


@pytest.mark.parametrize("method", ["adaptive", "gauss", "fpga-fixed"])
def test_tracking_matches_spot_detect_track_bit_for_bit(detect_cli, tmp_path, method):
    seq = rigid_sequence() if method == "adaptive" else gauss_sequence()
    d = tmp_path / method
    d.mkdir()
    for i, f in enumerate(seq):
        spot.save_image(f, d / f"frame_{i:03}.png")
    cli_frames = detect_cli(d, "-m", method, "--track")
    res = spot.track(seq, method)
    assert len(cli_frames) == len(res)
    total = 0
    for r, c in zip(res, cli_frames):
        cs = c["spots"]
        assert len(r.spots) == len(cs), r.frame
        assert r.reacquired == c["reacquired"], r.frame
        roi = c["roi"]
        assert r.roi == (None if roi is None else (roi["x"], roi["y"], roi["width"], roi["height"])), r.frame
        for row, s in zip(r.spots, cs):
            assert int(row["id"]) == s["id"] and int(row["flags"]) == s["flags"]
            for k in ("x", "y", "radius", "peak", "flux", "sigma_x", "sigma_y"):
                assert same(row[k], s[k]), (method, r.frame, k)
            for k in ("predicted", "filtered"):
                p = s[k] or {"x": None, "y": None}
                assert same(row[k + "_x"], p["x"]) and same(row[k + "_y"], p["y"]), (method, r.frame, k)
        total += len(cs)
    assert total >= 4 * len(seq) - 4
