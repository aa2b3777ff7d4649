"""detect, simulate, evaluate, crlb: the functions of ``import spot``."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._arrays import SPOT_DTYPE, TRUTH_DTYPE, as_image, as_images, table
from ._params import Params, resolve
from .errors import InvalidParameterError, ShapeError

__all__ = [
    "detect",
    "Scenario",
    "simulate",
    "evaluate",
    "Evaluation",
    "ErrorStats",
    "AxisStats",
    "crlb",
    "Crlb",
    "load_image",
    "save_image",
    "read_truth",
    "METHODS",
    "SCENARIOS",
]

#: Every method name, in the order ``spot methods`` lists them.
METHODS: Tuple[str, ...] = tuple(m for m, _ in _native.methods())

#: Every simulator scenario name.
SCENARIOS: Tuple[str, ...] = tuple(_native.scenario_names())


def _trace(d: Optional[dict], info: dict) -> Optional[dict]:
    if d is None:
        return None
    d = dict(d)
    d["frame"] = info
    return d


def detect(
    image: Any,
    method: Optional[str] = None,
    params: Union[Params, Mapping, None] = None,
    *,
    trace: bool = False,
    **overrides: Any,
):
    """Find and locate the spots in one frame, or in a list of frames.

    Parameters
    ----------
    image
        A 2-D ``numpy.ndarray`` of dtype ``uint8`` or ``uint16`` (``(height,
        width)``, x to the right, y down; the centre of the top-left pixel is
        ``(0, 0)``), **or a list/tuple of such arrays**, which are processed in
        parallel in Rust (one locator per worker, the GIL released). A 3-D array
        is refused (pass ``list(stack)``); other dtypes raise
        :class:`spot.DtypeError` (a ``TypeError``).

        No copy is made when the elements of a row are adjacent in memory
        (C-contiguous arrays, crops like ``a[10:50, 20:80]``, row steps like
        ``a[::2]``): the native code reads the numpy buffer in place. Any other
        layout (Fortran order, ``a[::2, ::2]``, negative strides, byte-swapped
        or misaligned data) is copied once into a packed buffer; the result is
        the same either way.
    method
        ``"auto"`` (the default: per spot the model the data support),
        ``"adaptive"`` (paper 1), ``"zernike"``, ``"gauss"``, ``"centroid"``,
        ``"fpga"`` (paper 2, f64 reference) or ``"fpga-fixed"`` (bit-accurate
        fixed-point model); see :data:`spot.METHODS`. Default: the method of
        ``params`` if given, else ``"auto"``.
    params
        A parameter object (:class:`spot.AdaptiveParams`, ...), a dict of
        parameters (partial; the rest keep their defaults), or ``None`` for the
        core's defaults.
    trace
        Also return the intermediate products (ROIs, thresholds, masks, edge
        points, sub-pixel edge points kept and rejected, fitted circles, FPGA
        candidate windows, NMS survivors, 6×6 ROIs, Kalman predictions, notes)
        as a dict of arrays, plus ``"frame"``: the frame-level facts
        (background, noise, searched ROI, and the signal depth used:
        ``bit_depth``, ``bit_shift``, ``saturation``, ``depth_source``; see
        :func:`spot.signal_depth`).
    **overrides
        Parameters set on top of ``params``, e.g. ``saturation=4095`` (for
        every method, like the CLI's ``--saturation``: set wherever the method
        keeps it, e.g. ``stream.saturation`` on the FPGA path),
        ``max_iterations=50``, nested as ``detector={"threshold": {"sigma": 5}}``,
        ``detector__threshold__sigma=5`` or ``**{"detector.threshold.sigma": 5}``.
        An unknown key raises :class:`spot.UnknownParameterError` listing the
        valid ones; a bad value :class:`spot.InvalidParameterError`.

    Returns
    -------
    numpy.ndarray
        A structured array of dtype :data:`spot.SPOT_DTYPE` (fields ``frame, id,
        x, y, radius, peak, flux, sigma_x, sigma_y, flags, method, predicted_x,
        predicted_y, filtered_x, filtered_y``), sorted as the core sorts (by
        ``y``, then ``x``), bit-identical to the Rust core and the ``spot`` CLI.
        With ``trace=True``: ``(spots, trace_dict)``. For a list of frames: a
        list of those, ``frame`` holding the list index.

    Examples
    --------
    >>> import numpy as np, spot
    >>> frames, truth = spot.simulate("paper2-snr", seed=1, frames=4)
    >>> spots = spot.detect(frames[0], "gauss")
    >>> float(np.hypot(spots["x"][0] - truth["x"][0], spots["y"][0] - truth["y"][0])) < 0.5
    True
    """
    config = resolve(method, params, overrides)
    if isinstance(image, (list, tuple)):
        frames = [as_image(im, f"image[{i}]") for i, im in enumerate(image)]
        out = []
        for cols, info, tr in _native.detect_frames(frames, config, trace):
            spots = table(cols, SPOT_DTYPE)
            out.append((spots, _trace(tr, info)) if trace else spots)
        return out
    frame = as_image(image)
    cols, info, tr = _native.detect_frame(frame, config, trace)
    spots = table(cols, SPOT_DTYPE)
    return (spots, _trace(tr, info)) if trace else spots


class Scenario:
    """A named, seeded simulator scenario, generated lazily frame by frame.

    ``Scenario(name, seed=0, **params)``: ``params`` are the fields of the core's
    ``ScenarioParams`` (``frames``, ``width``, ``height``, ``bits``, ``gain``,
    ``read_noise``, ``background``, ``hot_pixels``, ``diameter``, ``noise``
    (``"low"``/``"mid"``/``"high"``), ``edge_sigma``, ``diffraction``,
    ``snr_db``, ``spots_per_frame``, ``static_position``, ``mode``,
    ``distance_m``, ``fps``), exactly as ``spot simulate --set KEY=VALUE``
    takes them. Frame ``i`` is bit-identical to the one ``spot simulate`` writes
    with the same name, seed and parameters.
    """

    def __init__(self, name: str, seed: int = 0, **params: Any) -> None:
        self._s = _native.Scenario(name, seed, list(params.items()))

    @property
    def name(self) -> str:
        """Scenario name."""
        return self._s.name

    @property
    def width(self) -> int:
        """Frame width, px."""
        return self._s.width

    @property
    def height(self) -> int:
        """Frame height, px."""
        return self._s.height

    @property
    def params(self) -> dict:
        """The scenario parameters (``ScenarioParams``) in force."""
        return self._s.params()

    @property
    def sensor(self) -> dict:
        """The sensor model every frame is rendered with."""
        return self._s.sensor()

    def __len__(self) -> int:
        return len(self._s)

    def time(self, i: int) -> float:
        """Time of frame ``i``, s (``led-target``: ``i / fps``; others 0)."""
        return self._s.time(i)

    def frames(self, start: int = 0, stop: Optional[int] = None) -> Tuple[np.ndarray, np.ndarray]:
        """Frames ``start:stop`` as ``(stack, truth)``: a ``(n, height, width)``
        ``uint8``/``uint16`` array and a :data:`spot.TRUTH_DTYPE` table.
        Rendered in parallel in Rust."""
        stack, cols = self._s.frames(start, stop)
        return stack, table(cols, TRUTH_DTYPE)

    def frame(self, i: int) -> Tuple[np.ndarray, np.ndarray]:
        """Frame ``i`` as ``(image, truth)``."""
        if not 0 <= i < len(self):
            raise IndexError(f"frame {i} out of range 0..{len(self)}")
        stack, truth = self.frames(i, i + 1)
        return stack[0], truth

    def __iter__(self) -> Iterator[Tuple[np.ndarray, np.ndarray]]:
        for i in range(len(self)):
            yield self.frame(i)

    def __repr__(self) -> str:
        return f"Scenario({self.name!r}, seed={self.params['seed']}, frames={len(self)}, size={self.width}x{self.height})"


def simulate(scenario: str, seed: int = 0, **params: Any) -> Tuple[np.ndarray, np.ndarray]:
    """Frames and ground truth of a named scenario.

    ``scenario`` is one of :data:`spot.SCENARIOS` (``paper1-discs``,
    ``paper2-snr``, ``paper2-flicker``, ``paper2-small``, ``led-target``,
    ``noise-only``, ``saturated``, ``empty``); ``params`` as for
    :class:`spot.Scenario` (e.g. ``frames=20, snr_db=15``).

    Returns ``(frames, truth)``: a ``(n, height, width)`` ``uint8`` (``uint16``
    above 8 bits) array, bit-identical to the frames ``spot simulate`` writes,
    and a structured array of dtype :data:`spot.TRUTH_DTYPE` with each spot's
    true position and its Cramér–Rao bound (``crlb_x``, ``crlb_y``).

    Large scenarios (``led-target`` is 2432×2048 per frame) are better read
    lazily through :class:`spot.Scenario`.
    """
    return Scenario(scenario, seed, **params).frames()


@dataclass(frozen=True)
class AxisStats:
    """Bias, std (population) and RMSE of one coordinate's errors, px (``rmse² = bias² + std²``)."""

    bias: float
    std: float
    rmse: float


@dataclass(frozen=True)
class ErrorStats:
    """Error statistics of the matched estimates (errors = estimate − truth)."""

    #: Number of matched estimates.
    n: int
    #: x-axis bias / std / RMSE.
    x: AxisStats
    #: y-axis bias / std / RMSE.
    y: AxisStats
    #: Radial RMSE ``sqrt(mean(dx² + dy²))``, px.
    rmse_r: float
    #: RMS of the per-spot Cramér–Rao bounds on x (NaN if unknown), px.
    crlb_x: float
    #: RMS of the per-spot bounds on y, px.
    crlb_y: float
    #: Paper 1 eq. (32) generalised: ``|Σ(dx + dy)| / 2n`` (a bias metric).
    paper1_eq32: float
    #: RMSE_x / CRLB_x.
    ratio_x: float
    #: RMSE_y / CRLB_y.
    ratio_y: float
    #: Radial RMSE over ``sqrt(crlb_x² + crlb_y²)``.
    ratio: float


@dataclass(frozen=True)
class Evaluation:
    """Detections scored against ground truth (the core's ``Evaluation``)."""

    n_truth: int
    n_found: int
    n_matched: int
    #: matched / truth.
    recall: float
    #: matched / detections.
    precision: float
    errors: ErrorStats
    #: Paper 1 eq. (34) over the spots' error sequences (NaN when no id repeats).
    repeatability_eq34: float

    @classmethod
    def _from_dict(cls, d: dict) -> "Evaluation":
        e = dict(d["errors"])
        e["x"] = AxisStats(**e["x"])
        e["y"] = AxisStats(**e["y"])
        return cls(
            n_truth=d["n_truth"],
            n_found=d["n_found"],
            n_matched=d["n_matched"],
            recall=d["recall"],
            precision=d["precision"],
            errors=ErrorStats(**e),
            repeatability_eq34=d["repeatability_eq34"],
        )

    def to_dict(self) -> dict:
        """As nested dicts."""
        from dataclasses import asdict

        return asdict(self)

    def __str__(self) -> str:
        s = self.errors
        return (
            f"matched {self.n_matched}/{self.n_truth} truth, {self.n_found} found "
            f"(recall {self.recall:.3f}, precision {self.precision:.3f})\n"
            f"x: bias {s.x.bias:+.4f} std {s.x.std:.4f} rmse {s.x.rmse:.4f} px, crlb {s.crlb_x:.4f}, rmse/crlb {s.ratio_x:.3f}\n"
            f"y: bias {s.y.bias:+.4f} std {s.y.std:.4f} rmse {s.y.rmse:.4f} px, crlb {s.crlb_y:.4f}, rmse/crlb {s.ratio_y:.3f}\n"
            f"radial rmse {s.rmse_r:.4f} px, rmse/crlb {s.ratio:.3f}"
        )


def _column(a: np.ndarray, name: str, dtype: Any) -> np.ndarray:
    return np.ascontiguousarray(a[name], dtype=dtype)


def _as_table(x: Any, what: str) -> np.ndarray:
    if isinstance(x, (list, tuple)):
        arrays = [np.asarray(t) for t in x]
        if not arrays:
            return np.empty(0, dtype=SPOT_DTYPE)
        for i, t in enumerate(arrays):
            if t.dtype.names is None:
                raise TypeError(f"{what}[{i}] must be a structured array (from spot.detect), got dtype {t.dtype}")
        if "frame" not in arrays[0].dtype.names:
            # Per-frame tables without a frame column: the list index is the frame.
            arrays = [
                _with_frame(t, i) for i, t in enumerate(arrays)
            ]
        return np.concatenate([t[list(arrays[0].dtype.names)] for t in arrays]) if len(arrays) > 1 else arrays[0]
    a = np.asarray(x)
    if a.dtype.names is None:
        raise TypeError(f"{what} must be a structured array with fields frame, x, y (as spot.detect / spot.simulate return), got dtype {a.dtype}")
    return a


def _with_frame(t: np.ndarray, i: int) -> np.ndarray:
    out = np.empty(len(t), dtype=[("frame", "<i8")] + [(n, t.dtype[n]) for n in t.dtype.names])
    out["frame"] = i
    for n in t.dtype.names:
        out[n] = t[n]
    return out


def evaluate(truth: Any, results: Any, gate: float = 2.0) -> Evaluation:
    """Score detections against ground truth (as ``spot eval`` does).

    ``truth``: a structured array with fields ``frame, x, y`` and optionally
    ``id`` (for the repeatability metric) and ``crlb_x, crlb_y`` (for RMSE/CRLB),
    e.g. the truth of :func:`spot.simulate`. ``results``: a structured array
    with ``frame, x, y`` (from :func:`spot.detect` on a list of frames, or
    ``numpy.concatenate`` of them), or the list itself. Detections are matched
    to truth frame by frame, one to one, nearest first, within ``gate`` px.

    Returns an :class:`Evaluation`: recall, precision, bias / std / RMSE per
    axis, radial RMSE, the RMS Cramér–Rao bound and the ratios RMSE/CRLB,
    paper 1's eqs. (32) and (34).
    """
    if not (isinstance(gate, (int, float)) and math.isfinite(gate) and gate > 0):
        raise InvalidParameterError(f"invalid parameter `gate` = {gate!r}: a finite number of pixels > 0")
    t = _as_table(truth, "truth")
    r = _as_table(results, "results")
    for name, a in (("truth", t), ("results", r)):
        missing = [f for f in ("frame", "x", "y") if f not in a.dtype.names]
        if missing:
            raise ShapeError(f"{name} has no field(s) {', '.join(missing)}; fields: {', '.join(a.dtype.names)}")
    has_crlb = "crlb_x" in t.dtype.names and "crlb_y" in t.dtype.names
    ids = _column(t, "id", np.int64) if "id" in t.dtype.names else np.arange(len(t), dtype=np.int64)
    d = _native.evaluate_columns(
        _column(t, "frame", np.int64),
        ids,
        _column(t, "x", np.float64),
        _column(t, "y", np.float64),
        _column(t, "crlb_x", np.float64) if has_crlb else None,
        _column(t, "crlb_y", np.float64) if has_crlb else None,
        _column(r, "frame", np.int64),
        _column(r, "x", np.float64),
        _column(r, "y", np.float64),
        float(gate),
    )
    return Evaluation._from_dict(d)


@dataclass(frozen=True)
class Crlb:
    """A Cramér–Rao lower bound of one spot (the core's ``sim::crlb::Crlb``)."""

    #: Bound on the std of an unbiased x estimate, px (∞ if not identifiable).
    sigma_x: float
    #: Same for y.
    sigma_y: float
    #: Parameter names, in the order of the matrices.
    params: Tuple[str, ...]
    #: Fisher information matrix.
    fisher: np.ndarray = field(repr=False)
    #: Its inverse (bound on the covariance), ``None`` when singular.
    covariance: Optional[np.ndarray] = field(repr=False)
    #: Number of pixels summed.
    pixels: int = 0


def crlb(
    x: float,
    y: float,
    amplitude: float,
    *,
    sigma: Optional[float] = None,
    sigma_x: Optional[float] = None,
    sigma_y: Optional[float] = None,
    theta: float = 0.0,
    diameter: Optional[float] = None,
    edge_sigma: float = 0.6,
    bits: int = 8,
    noise: Optional[float] = None,
    full_scale: Optional[int] = None,
    background: Optional[float] = None,
    sensor: Optional[Mapping[str, Any]] = None,
    window: Optional[Tuple[int, int, int, int]] = None,
    frame: Optional[Tuple[int, int]] = None,
    free_amplitude: bool = True,
    free_background: bool = True,
    free_width: bool = True,
    censoring: bool = True,
) -> Crlb:
    """The Cramér–Rao lower bound on the position of one spot.

    The spot (centre ``x, y`` in frame pixels, ``amplitude`` DN above background)
    is a Gaussian of ``sigma`` px, an elliptical Gaussian (``sigma_x``,
    ``sigma_y``, ``theta`` rad), or a blurred disc (``diameter``, ``edge_sigma``
    px): give exactly one of ``sigma``, ``sigma_x``+``sigma_y``, ``diameter``.

    The sensor is the core's default ``bits``-bit camera (shot + read noise,
    background 10 DN at 8 bits), or, with ``noise`` (total std, DN), pure
    additive Gaussian noise (paper 2's SNR set-up); ``full_scale`` and
    ``background`` override those, ``sensor`` any field of the core's ``Sensor``
    (``gain``, ``read_noise``, ``gradient``, ``quantize`` ...).

    ``window`` ``(x, y, width, height)`` restricts the pixels (default: the
    spot's whole support; a 6×6 window is paper 2's ROI), ``frame`` ``(width,
    height)`` clips it to a frame. Nuisance parameters (amplitude, background,
    width) are estimated jointly unless fixed with ``free_*=False``;
    ``censoring`` treats clipped pixels as censored observations.

    >>> b = crlb(20.3, 19.8, 100.0, sigma=2.0, noise=5.0, full_scale=65535, background=1000.0)
    >>> round(b.sigma_x / (5.0 / 100.0), 2)
    0.82
    """
    shapes = [sigma is not None, sigma_x is not None or sigma_y is not None, diameter is not None]
    if sum(shapes) != 1:
        raise InvalidParameterError(
            "invalid parameter `profile`: give exactly one of sigma= (Gaussian), sigma_x= and sigma_y= (elliptical) or diameter= (disc)"
        )
    if sigma is not None:
        profile, a, b = "gaussian", float(sigma), 0.0
    elif diameter is not None:
        profile, a, b = "disc", float(diameter), float(edge_sigma)
    else:
        if sigma_x is None or sigma_y is None:
            raise InvalidParameterError("invalid parameter `profile`: an elliptical spot needs both sigma_x and sigma_y")
        profile, a, b = "elliptical", float(sigma_x), float(sigma_y)
    d = _native.crlb(
        float(x),
        float(y),
        float(amplitude),
        profile,
        a,
        b,
        float(theta),
        int(bits),
        None if noise is None else float(noise),
        full_scale,
        None if background is None else float(background),
        list(sensor.items()) if sensor else None,
        window,
        frame,
        free_amplitude,
        free_background,
        free_width,
        censoring,
    )
    return Crlb(
        sigma_x=d["sigma_x"],
        sigma_y=d["sigma_y"],
        params=tuple(d["params"]),
        fisher=d["fisher"],
        covariance=d["covariance"],
        pixels=d["pixels"],
    )


def load_image(path: Union[str, os.PathLike], colour: str = "mean") -> np.ndarray:
    """Read an 8- or 16-bit PNG, TIFF, BMP or PGM file into a 2-D array, as
    ``spot detect`` reads it (colour images become grey by ``colour``: ``mean``,
    ``luma``, ``red``, ``green``, ``blue`` or ``refuse``)."""
    return _native.load_image(os.fspath(path), colour)


def signal_depth(image: np.ndarray) -> dict:
    """The bit depth and saturation level every method infers for a 2-D
    ``uint8``/``uint16`` array when nothing is declared: ``{"bit_depth",
    "bit_shift", "saturation", "storage_bits", "depth_source"}``. 12-bit data in
    16-bit words (maximum <= 4095) gives 12 bits, saturation 4095; shifted left
    by 4 (every value a multiple of 16) 12 bits, shift 4, saturation 65520; a
    frame that uses the full 16 bits stays 16-bit. ``detect`` applies the same
    rule (``saturation=`` overrides it) and reports it, per frame, in the
    ``"frame"`` entry of its trace."""
    return _native.signal_depth(as_image(image))


def save_image(image: np.ndarray, path: Union[str, os.PathLike]) -> None:
    """Write a 2-D ``uint8``/``uint16`` array to an image file (format from the
    extension: ``.png``, ``.tif``, ``.pgm`` ...), as ``spot simulate`` writes frames."""
    _native.save_image(as_image(image), os.fspath(path))


def read_truth(path_or_text: Union[str, os.PathLike]) -> np.ndarray:
    """Read a ground-truth CSV (``truth.csv`` of ``spot simulate``) into a
    :data:`spot.TRUTH_DTYPE` table. Accepts a path or the CSV text itself."""
    p = os.fspath(path_or_text)
    text = p if "\n" in p else open(p, encoding="utf-8").read()
    return table(_native.read_truth_csv(text), TRUTH_DTYPE)
