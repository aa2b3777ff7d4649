"""spot: sub-pixel localisation of bright compact spots.

LED markers, laser spots and stars in 8- and 16-bit frames, located to 0.01 px
and measured against the Cramér–Rao bound. A thin layer over the Rust core
``spot-core``: every result is bit-identical to the Rust library and the
``spot`` command line.

Coordinates: ``x`` to the right, ``y`` down, in pixels of the frame; the centre
of the top-left pixel is ``(0, 0)`` (as in OpenCV moments and photutils).

Main entry points
-----------------
:func:`detect`
    spots of one frame (2-D ``uint8``/``uint16`` array) or a list of frames
    (in parallel), as a numpy structured array.
:class:`AutoParams`, :class:`AdaptiveParams`, :class:`ZernikeParams`, :class:`GaussParams`, :class:`CentroidParams`, :class:`FpgaParams`, :class:`FpgaFixedParams`
    the parameters of each method, defaults read from the core.
:class:`Tracker`, :func:`track`
    multi-frame tracking with stable ids, paper 1's predicted ROI and
    same-frame re-acquisition (:class:`TrackerParams`, :class:`TrackedFrame`).
:func:`simulate`, :class:`Scenario`
    the seeded simulator's scenarios (frames + ground truth with CRLB).
:func:`evaluate`, :func:`crlb`
    bias / std / RMSE against truth, RMSE / CRLB; the bound of one spot.
:mod:`spot.fpga`
    paper 2's fixed-point model, bit-width audit, cycle report, golden vectors.
:class:`SpotError`
    the base of every exception (see :mod:`spot.errors`).
"""

from __future__ import annotations

from . import _native
from ._arrays import SPOT_DTYPE, TRUTH_DTYPE, Flags
from ._params import PARAMS, ParamGroup, Params, params_class
from ._api import (
    METHODS,
    SCENARIOS,
    AxisStats,
    Crlb,
    ErrorStats,
    Evaluation,
    Scenario,
    crlb,
    detect,
    evaluate,
    load_image,
    read_truth,
    save_image,
    signal_depth,
    simulate,
)
from ._track import TRACK_DTYPE, TrackedFrame, Tracker, TrackerParams, track
from .errors import (
    BufferSizeError,
    DecodeError,
    DtypeError,
    EmptyImageError,
    FixedPointOverflowError,
    ImageError,
    InternalError,
    InvalidParameterError,
    ParameterError,
    ParseError,
    RectOutOfBoundsError,
    ShapeError,
    SpotError,
    SpotIOError,
    UnknownMethodError,
    UnknownParameterError,
    UnknownScenarioError,
    UnsupportedFormatError,
)
from . import errors, fpga

__version__: str = _native.__version__

AutoParams = PARAMS["auto"]
AdaptiveParams = PARAMS["adaptive"]
ZernikeParams = PARAMS["zernike"]
GaussParams = PARAMS["gauss"]
CentroidParams = PARAMS["centroid"]
FpgaParams = PARAMS["fpga"]
FpgaFixedParams = PARAMS["fpga-fixed"]

__all__ = [
    "__version__",
    "detect",
    "signal_depth",
    "METHODS",
    "SCENARIOS",
    "SPOT_DTYPE",
    "TRUTH_DTYPE",
    "Flags",
    "Params",
    "ParamGroup",
    "params_class",
    "AutoParams",
    "AdaptiveParams",
    "ZernikeParams",
    "GaussParams",
    "CentroidParams",
    "FpgaParams",
    "FpgaFixedParams",
    "Tracker",
    "TrackerParams",
    "TrackedFrame",
    "track",
    "TRACK_DTYPE",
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
    "fpga",
    "errors",
    "SpotError",
    "ImageError",
    "EmptyImageError",
    "BufferSizeError",
    "RectOutOfBoundsError",
    "ShapeError",
    "DtypeError",
    "ParameterError",
    "InvalidParameterError",
    "UnknownParameterError",
    "UnknownMethodError",
    "UnknownScenarioError",
    "UnsupportedFormatError",
    "DecodeError",
    "ParseError",
    "FixedPointOverflowError",
    "SpotIOError",
    "InternalError",
]
