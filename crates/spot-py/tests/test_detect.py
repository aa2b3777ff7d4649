"""spot.detect: inputs, layouts (zero-copy), outputs, trace, error paths."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

import spot
from spot import _native


def gaussian_frame(w=64, h=48, spots=((20.3, 30.7, 3000.0, 1.5),), bg=100.0, dtype=np.uint16, noise=0.0, seed=0):
    """Pixel-integrated Gaussian spots (erf differences), like the core's doc example."""
    from math import erf, sqrt

    def frac(c, mu, s):
        return 0.5 * (erf((c + 0.5 - mu) / (sqrt(2) * s)) - erf((c - 0.5 - mu) / (sqrt(2) * s)))

    img = np.full((h, w), bg, dtype=np.float64)
    for x0, y0, peak, s in spots:
        fx = np.array([frac(c, x0, s) for c in range(w)])
        fy = np.array([frac(r, y0, s) for r in range(h)])
        img += peak * 2 * np.pi * s * s * np.outer(fy, fx)
    if noise:
        img += np.random.default_rng(seed).normal(0, noise, img.shape)
    info = np.iinfo(dtype)
    return np.clip(np.round(img), 0, info.max).astype(dtype)


def test_installed_wheel_is_what_is_tested():
    if os.environ.get("SPOT_EXPECT_INSTALLED"):
        assert "site-packages" in Path(spot.__file__).parts, spot.__file__
    assert spot.__version__
    assert Path(_native.__file__).name.startswith("_native")


def test_detect_returns_the_documented_structured_array():
    img = gaussian_frame()
    s = spot.detect(img, "gauss")
    assert s.dtype == spot.SPOT_DTYPE
    assert s.dtype.names[:13] == ("frame", "id", "x", "y", "radius", "peak", "flux", "flux_err", "sigma_x", "sigma_y", "flags", "method", "model")
    assert len(s) == 1
    assert abs(s["x"][0] - 20.3) < 0.01 and abs(s["y"][0] - 30.7) < 0.01
    assert s["method"][0] == "gauss" and s["frame"][0] == 0 and s["id"][0] == 0
    assert abs(s["radius"][0] - 1.5) < 0.01  # σ for Gaussian models
    assert s["flags"][0] == 0


@pytest.mark.parametrize("method", spot.METHODS)
def test_every_method_runs_on_both_bit_depths(method):
    if method in ("adaptive", "zernike"):
        stack, truth = spot.simulate("paper1-discs", seed=2, frames=1)
    else:
        stack, truth = spot.simulate("paper2-small", seed=2, frames=1)
    # the same scene in 8-bit and in 16-bit storage (values scaled by 257)
    for frame in (stack[0], stack[0].astype(np.uint16) * 257):
        s = spot.detect(frame, method)
        assert len(s) >= len(truth) - 1, (method, frame.dtype, len(s))
        assert (s["method"] == method).all()
        # sorted as the core sorts: by y, then x, ids 0..n
        order = np.lexsort((s["x"], s["y"]))
        assert (order == np.arange(len(s))).all()
        assert (s["id"] == np.arange(len(s))).all()


def test_results_are_sorted_by_y_then_x():
    img = gaussian_frame(w=128, h=100, spots=((100.2, 30.4, 20000, 1.4), (10.7, 10.6, 20000, 1.4), (50.1, 75.3, 20000, 1.4), (30.3, 30.9, 20000, 1.4)), bg=1000)
    for m in spot.METHODS:
        if m in ("adaptive", "zernike"):
            continue  # disc methods: see test_every_method_runs_on_both_bit_depths
        s = spot.detect(img, m)
        assert list(np.round(s["x"])) == [11.0, 100.0, 30.0, 50.0], m


def test_a_spot_at_a_known_position_in_the_coordinate_convention():
    # pixel centres at integers: a spot centred exactly on pixel (12, 7)
    img = gaussian_frame(w=32, h=24, spots=((12.0, 7.0, 5000.0, 1.2),))
    for m in ("gauss", "centroid"):
        s = spot.detect(img, m)
        assert abs(s["x"][0] - 12.0) < 1e-3 and abs(s["y"][0] - 7.0) < 1e-3, m


# ---------------------------------------------------------------- layouts


def big_frame():
    # 16-bit, peaks far above the noise and below saturation (the FPGA path
    # works on the top 8 bits of a 16-bit stream by default)
    return gaussian_frame(
        w=120, h=90, spots=((30.3, 20.6, 30000, 1.5), (80.8, 25.2, 25000, 1.6), (50.4, 70.1, 28000, 1.5)), bg=1000, noise=40.0, seed=4
    )


@pytest.mark.parametrize(
    "name,make,borrowed",
    [
        ("c-contiguous", lambda a: a, True),
        ("crop", lambda a: a[5:85, 10:110], True),
        ("row step", lambda a: a[::2, :], True),
        ("column step", lambda a: a[::2, ::2], False),
        ("fortran", lambda a: np.asfortranarray(a), False),
        ("negative stride", lambda a: a[::-1, :], False),
        ("transposed view", lambda a: a.T, False),
        ("read-only", lambda a: _readonly(a), True),
    ],
)
def test_strided_and_fortran_arrays_give_the_answer_of_a_packed_copy(name, make, borrowed):
    base = big_frame()
    view = make(base)
    packed = np.ascontiguousarray(view)
    is_borrowed, stride = _native._view_info(view)
    assert is_borrowed == borrowed, f"{name}: borrowed={is_borrowed}"
    if borrowed and view.ndim == 2 and view.shape[0] > 1:
        assert stride == view.strides[0] // view.itemsize
    for m in ("gauss", "centroid", "fpga-fixed"):
        a, b = spot.detect(view, m), spot.detect(packed, m)
        assert len(a) == len(b) and len(a) > 0, (name, m)
        assert a.tobytes() == b.tobytes(), f"{name} {m}: results differ from a packed copy"


def _readonly(a):
    b = a.copy()
    b.flags.writeable = False
    return b


def test_the_view_is_read_in_place_not_copied():
    """Zero copy: the native side sees the numpy buffer itself (writes to the
    parent array between calls change the result of a crop view)."""
    base = big_frame()
    view = base[:, 20:100]
    before = spot.detect(view, "centroid")
    base[:, 20:100] = 100  # wipe the spots through the parent
    assert len(before) >= 2 and len(spot.detect(view, "centroid")) == 0


def test_byte_swapped_uint16_is_converted():
    a = big_frame()
    swapped = a.astype(">u2")
    assert spot.detect(swapped, "gauss").tobytes() == spot.detect(a, "gauss").tobytes()


def test_one_pixel_and_one_row_frames_do_not_fail():
    for a in (np.zeros((1, 1), np.uint8), np.full((1, 50), 7, np.uint16), np.zeros((50, 1), np.uint8)):
        for m in spot.METHODS:
            assert len(spot.detect(a, m)) == 0


def test_flat_saturated_and_noise_frames_find_nothing():
    for scen in ("saturated", "empty", "noise-only"):
        stack, truth = spot.simulate(scen, seed=1, frames=1)
        assert len(truth) == 0
        for m in spot.METHODS:
            assert len(spot.detect(stack[0], m)) == 0, (scen, m)


# ---------------------------------------------------------------- lists


def test_a_list_is_processed_in_order_and_equals_single_calls():
    stack, _ = spot.simulate("paper2-small", seed=9, frames=6)
    frames = [stack[i] for i in range(6)]
    out = spot.detect(frames, "gauss")
    assert isinstance(out, list) and len(out) == 6
    for i, s in enumerate(out):
        single = spot.detect(frames[i], "gauss")
        single["frame"] = i
        assert s.tobytes() == single.tobytes()
    assert spot.detect([], "gauss") == []
    # tuples too, with traces
    pairs = spot.detect(tuple(frames[:2]), "fpga", trace=True)
    assert len(pairs) == 2 and isinstance(pairs[0][1], dict)


def test_an_error_in_a_list_names_the_frame():
    frames = [np.zeros((8, 8), np.uint8), np.zeros((0, 8), np.uint8)]
    with pytest.raises(spot.EmptyImageError) as e:
        spot.detect(frames, "gauss")
    assert e.value.frame == 1 and "frame 1" in str(e.value)
    with pytest.raises(spot.DtypeError, match=r"image\[1\]"):
        spot.detect([frames[0], frames[0].astype(np.float32)], "gauss")


# ---------------------------------------------------------------- trace


def test_trace_holds_the_intermediate_products_as_arrays():
    stack, truth = spot.simulate("paper1-discs", seed=3, frames=1)
    s, t = spot.detect(stack[0], "adaptive", trace=True)
    assert len(s) == 9
    for k in ("rois_predicted", "rois_measured", "spot_regions", "fpga_rois"):
        assert t[k].ndim == 2 and t[k].shape[1] == 4 and t[k].dtype == np.int64
    for k in ("canny_edges", "sobel_edges", "subpixel_kept", "subpixel_rejected", "fpga_candidates", "nms_survivors", "kalman_predictions"):
        assert t[k].ndim == 2 and t[k].shape[1] == 2
    assert t["circles"].shape == (9, 3)
    assert len(t["subpixel_kept"]) > 9 * 20
    # the circles are the spots (frame coordinates)
    assert np.allclose(np.sort(t["circles"][:, 0]), np.sort(s["x"]), atol=0.05)
    assert set(t["thresholds"]) == {"rect", "name", "value"}
    assert "otsu" in t["thresholds"]["name"]
    for rect, bits in t["masks"]:
        assert bits.shape == (rect[3], rect[2]) and bits.dtype == bool
    assert t["frame"]["width"] == stack.shape[2] and "background" in t["frame"]
    # The kept edge points form rings about the centres. (The circles carry the
    # disc refinement's plateau radius R; the edge of a clipped disc lies
    # outside R, about 0.5 px at this exposure, so the rings are wider.)
    c = t["circles"]
    r = np.min(np.hypot(t["subpixel_kept"][:, None, 0] - c[None, :, 0], t["subpixel_kept"][:, None, 1] - c[None, :, 1]), axis=1)
    lo, mid, hi = np.percentile(r, [5, 50, 95])
    assert hi - lo < 0.6 and abs(mid - np.median(c[:, 2])) < 1.0, (lo, mid, hi)


def test_fpga_trace_has_candidate_windows_and_rois():
    stack, _ = spot.simulate("paper2-small", seed=3, frames=1)
    s, t = spot.detect(stack[0], "fpga-fixed", trace=True)
    assert len(t["fpga_candidates"]) >= len(s) > 0
    assert len(t["nms_survivors"]) >= len(s)
    assert (t["fpga_rois"][:, 2:] == 6).all()


def test_no_trace_by_default():
    assert isinstance(spot.detect(np.zeros((8, 8), np.uint8)), np.ndarray)


# ---------------------------------------------------------------- error paths


@pytest.mark.parametrize(
    "bad,exc,match",
    [
        (np.zeros((8, 8), np.float64), spot.DtypeError, "uint8 or uint16"),
        (np.zeros((8, 8), np.int32), spot.DtypeError, "uint8 or uint16"),
        (np.zeros((8, 8), np.int16), spot.DtypeError, "uint8 or uint16"),
        (np.zeros((8, 8), bool), spot.DtypeError, "uint8 or uint16"),
        (np.zeros((4, 8, 8), np.uint8), spot.ShapeError, "2-D"),
        (np.zeros((8, 8, 3), np.uint8), spot.ShapeError, "colour"),
        (np.zeros(8, np.uint8), spot.ShapeError, "2-D"),
        (np.zeros((0, 8), np.uint8), spot.EmptyImageError, "empty image"),
        (np.zeros((8, 0), np.uint16), spot.EmptyImageError, "empty image"),
        ([[1, 2], [3, 4]], spot.DtypeError, "numpy array"),
        ("frame.png", spot.DtypeError, "numpy array"),
        (None, spot.DtypeError, "numpy array"),
    ],
)
def test_bad_images_raise_typed_errors(bad, exc, match):
    with pytest.raises(exc, match=match):
        spot.detect(bad, "gauss")


def test_dtype_errors_are_type_errors_and_shape_errors_value_errors():
    with pytest.raises(TypeError):
        spot.detect(np.zeros((8, 8), np.float64))
    with pytest.raises(ValueError):
        spot.detect(np.zeros((2, 8, 8), np.uint8))
    with pytest.raises(spot.SpotError):
        spot.detect(np.zeros((0, 0), np.uint8))


def test_the_native_layer_refuses_bad_arrays_too():
    # Bypassing the Python checks must still give typed errors, not panics.
    cfg = _native.Config.default("gauss")
    with pytest.raises(spot.DtypeError, match="uint8 or uint16"):
        _native.detect_frame(np.zeros((4, 4), np.float32), cfg)
    with pytest.raises(spot.ShapeError):
        _native.detect_frame(np.zeros((2, 4, 4), np.uint8), cfg)
    with pytest.raises(spot.DtypeError):
        _native.detect_frame([1, 2, 3], cfg)


def test_unknown_method_names_the_valid_ones():
    with pytest.raises(spot.UnknownMethodError) as e:
        spot.detect(np.zeros((8, 8), np.uint8), "gaussian")
    assert "fpga-fixed" in str(e.value) and e.value.valid == list(spot.METHODS)
    # the CLI's spellings are accepted
    spot.detect(np.zeros((8, 8), np.uint8), "FPGA_fixed")


def test_unknown_keyword_names_the_valid_keys():
    with pytest.raises(spot.UnknownParameterError) as e:
        spot.detect(np.zeros((8, 8), np.uint8), "gauss", max_iteration=5)
    assert "max_iteration" in str(e.value) and "max_iterations" in str(e.value)
    assert "detector.threshold.sigma" in e.value.valid
    assert isinstance(e.value, TypeError)  # like any unexpected keyword


@pytest.mark.parametrize(
    "method,kw,name",
    [
        ("gauss", {"detector__threshold__sigma": float("nan")}, "detector.threshold.sigma"),
        ("gauss", {"detector__threshold__sigma": -1.0}, "threshold.sigma"),
        ("adaptive", {"blur__sigma": float("inf")}, "blur.sigma"),
        ("adaptive", {"blur__sigma": -0.5}, "sigma"),
        ("centroid", {"detector__components__min_area": -3}, "detector.components.min_area"),
        ("fpga", {"roi__size": 0}, "size"),
        ("gauss", {"max_iterations": "many"}, "max_iterations"),
    ],
)
def test_nan_negative_and_wrong_type_parameters_are_refused(method, kw, name):
    with pytest.raises(spot.InvalidParameterError) as e:
        spot.detect(np.zeros((8, 8), np.uint8), method, **kw)
    assert name in str(e.value), str(e.value)
    assert isinstance(e.value, ValueError)


def test_params_of_another_method_are_refused_with_a_hint():
    with pytest.raises(spot.ParameterError, match="GaussParams"):
        spot.detect(np.zeros((8, 8), np.uint8), "adaptive", spot.GaussParams())
    # fpga and fpga-fixed share one parameter struct
    s = spot.detect(np.zeros((8, 8), np.uint8), "fpga-fixed", spot.FpgaParams())
    assert len(s) == 0
    with pytest.raises(TypeError, match="params must be"):
        spot.detect(np.zeros((8, 8), np.uint8), "gauss", params=42)


def test_params_method_is_used_when_method_is_left_out():
    img = gaussian_frame()
    assert spot.detect(img, params=spot.CentroidParams())["method"][0] == "centroid"
    assert spot.detect(img, params={"max_iterations": 30}, method="gauss")["method"][0] == "gauss"
    assert spot.detect(img, params={"method": "gauss", "params": {"max_iterations": 30}})["method"][0] == "gauss"


def test_saturation_and_flags():
    img = gaussian_frame(w=40, h=40, spots=((20.2, 19.6, 300.0, 1.5),), bg=10, dtype=np.uint8)
    assert img.max() == 255
    s = spot.detect(img, "gauss")
    assert s["flags"][0] & spot.Flags.SATURATED
    # a higher saturation level than the data: not saturated
    s2 = spot.detect(img.astype(np.uint16), "gauss", saturation=4095)
    assert not (s2["flags"][0] & spot.Flags.SATURATED)
    assert spot.Flags.SATURATED == 1 and "BORDER" in spot.Flags.__members__


def test_a_rust_panic_never_reaches_python():
    with pytest.raises(spot.InternalError, match="boom") as e:
        _native._panic_for_test("boom")
    assert isinstance(e.value, spot.SpotError) and isinstance(e.value, Exception)


def test_every_core_error_variant_maps_to_its_class_with_its_fields():
    classes = _native._error_classes()
    assert set(classes) == {
        "EmptyImage", "BufferSize", "RectOutOfBounds", "InvalidParameter", "UnknownParameter", "UnknownMethod",
        "UnknownScenario", "UnsupportedFormat", "Decode", "Parse", "Overflow", "Io",
    }
    for variant, cls_name in classes.items():
        cls = getattr(spot, cls_name)
        assert issubclass(cls, spot.SpotError) and cls.__doc__
        with pytest.raises(cls) as e:
            _native._raise_for_test(variant)
        assert str(e.value)
    with pytest.raises(spot.UnknownParameterError) as e:
        _native._raise_for_test("UnknownParameter")
    assert e.value.valid == ["a", "b.c"] and e.value.name == "bogus"
    with pytest.raises(spot.InvalidParameterError) as e:
        _native._raise_for_test("InvalidParameter")
    assert e.value.name == "blur.sigma" and e.value.value == "NaN"
    with pytest.raises(spot.FixedPointOverflowError) as e:
        _native._raise_for_test("Overflow")
    assert e.value.value == -(1 << 70) and e.value.format == "s(48,12)"
    with pytest.raises(spot.SpotIOError) as e:
        _native._raise_for_test("Io")
    assert isinstance(e.value, OSError) and e.value.errno == 2 and e.value.filename == "/no/such/file"
    # Python's own OSError text: the OS's description, not "None".
    assert e.value.strerror == "No such file or directory"
    assert str(e.value) == "[Errno 2] No such file or directory: '/no/such/file'"
    with pytest.raises(spot.RectOutOfBoundsError) as e:
        _native._raise_for_test("RectOutOfBounds")
    assert e.value.rect == (1, 2, 30, 40)
    with pytest.raises(spot.ParseError) as e:
        _native._raise_for_test("Parse")
    assert e.value.line == 7


def test_image_files_round_trip_and_io_errors(tmp_path):
    a = big_frame()
    for ext in ("png", "tif", "pgm"):
        p = tmp_path / f"f.{ext}"
        spot.save_image(a, p)
        b = spot.load_image(p)
        assert b.dtype == a.dtype and np.array_equal(a, b)
    a8 = (a // 256).astype(np.uint8)
    spot.save_image(a8, tmp_path / "g.png")
    assert spot.load_image(tmp_path / "g.png").dtype == np.uint8
    with pytest.raises(spot.SpotIOError) as e:
        spot.load_image(tmp_path / "missing.png")
    assert isinstance(e.value, OSError) and "missing.png" in str(e.value)
    assert e.value.errno == 2 and e.value.strerror and "None" not in str(e.value), str(e.value)
    assert str(e.value) == f"[Errno 2] {e.value.strerror}: {str(tmp_path / 'missing.png')!r}"
    (tmp_path / "junk.png").write_bytes(b"not a png")
    with pytest.raises(spot.DecodeError):
        spot.load_image(tmp_path / "junk.png")


def test_saturation_shortcut_works_for_every_method():
    img = big_frame()
    for method, field in (("zernike", {"pipeline": {"saturation": 40000}}), ("fpga", {"stream": {"saturation": 40000}})):
        a = spot.detect(img, method, saturation=40000)
        b = spot.detect(img, method, spot.params_class(method)(**field))
        assert a.tobytes() == b.tobytes(), method
    for bad in (-1, 2.5, "high", 2**40):
        with pytest.raises(spot.InvalidParameterError, match="saturation"):
            spot.detect(img, "fpga", saturation=bad)
    assert len(spot.detect(img, "fpga", saturation=None)) == 3
