"""Paper 2's FPGA path: the f64 reference and the bit-accurate fixed-point model,
the bit-width audit, the cycle / frame-rate report and golden vectors.

>>> import spot, spot.fpga
>>> frames, truth = spot.simulate("paper2-small", seed=3, frames=2)
>>> model = spot.fpga.Model()              # fixed point, default (corrected) parameters
>>> spots = model.locate(frames[0])        # one frame, no tracks
>>> report = model.audit()                 # per-signal range seen so far
>>> report.overflows
0
>>> spot.fpga.cycle_report(2432, 2048).stream_bound_ms < 6.3   # paper 2 eq. (20): 6.2 ms
True
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Dict, Iterable, List, Mapping, Optional, Tuple, Union

import numpy as np

from . import _native
from ._arrays import SPOT_DTYPE, as_image, as_images, table
from ._params import PARAMS, Params, resolve

__all__ = [
    "Model",
    "run",
    "audit",
    "AuditReport",
    "cycle_report",
    "CycleReport",
    "CYCLE_DEFAULTS",
    "record_vectors",
    "write_vectors",
    "read_vectors",
    "replay_vectors",
    "VectorSet",
    "vector_preset",
    "POSITION_FRAC_BITS",
]

#: Fraction bits of the fixed-point model's reported positions (multiples of 2⁻¹⁰ px).
POSITION_FRAC_BITS: int = _native.FPGA_POSITION_FRAC_BITS

#: The cycle model's default parameters (``spot_core::fpga::cycles::CycleParams``).
CYCLE_DEFAULTS: Dict[str, Any] = _native.cycle_defaults()


@dataclass(frozen=True)
class AuditReport:
    """The bit-width audit: per declared signal, the values seen and whether the
    declared width held them."""

    #: One dict per signal: ``signal, format, signed, width, frac, events,
    #: min_raw, max_raw, max_abs, needed_bits, headroom_bits, overflows``.
    rows: Tuple[Dict[str, Any], ...]
    #: The core's text table.
    text: str

    @property
    def overflows(self) -> int:
        """Total values that did not fit their declared format."""
        return sum(r["overflows"] for r in self.rows)

    def row(self, signal: str) -> Dict[str, Any]:
        """The row of one signal (``KeyError`` if there is none)."""
        for r in self.rows:
            if r["signal"] == signal:
                return r
        raise KeyError(f"no signal {signal!r}; signals: {', '.join(r['signal'] for r in self.rows)}")

    def __str__(self) -> str:
        return self.text


class Model:
    """A stateful FPGA pipeline: ``fixed=True`` (default) the bit-accurate
    fixed-point model (``fpga-fixed``), ``fixed=False`` the f64 reference
    (``fpga``).

    ``params`` is a :class:`spot.FpgaParams` / :class:`spot.FpgaFixedParams`
    (or dict); ``**overrides`` set fields on top (``strict_overflow=True``
    makes an overflowing signal raise :class:`spot.FixedPointOverflowError`
    instead of saturating and flagging the spot).

    :meth:`locate` is single-frame detection (tracks untouched); :meth:`process`
    is the sequence API (α-β tracks, ROI fits at predictions, stable ids in
    ``id``, predictions in ``predicted_*``, filtered positions in
    ``filtered_*``). Calls from several threads are serialised.
    """

    def __init__(self, params: Union[Params, Mapping, None] = None, *, fixed: bool = True, **overrides: Any) -> None:
        config = resolve("fpga-fixed" if fixed else "fpga", params, overrides)
        self._m = _native.FpgaModel(config)
        self._frame = 0

    @property
    def method(self) -> str:
        """``"fpga-fixed"`` or ``"fpga"``."""
        return self._m.method

    def locate(self, image: np.ndarray, *, trace: bool = False):
        """Single-frame detection (as :func:`spot.detect` with this method)."""
        cols, info, tr = self._m.locate(as_image(image), trace)
        spots = table(cols, SPOT_DTYPE)
        return (spots, dict(tr, frame=info)) if trace else spots

    def process(self, image: np.ndarray, *, trace: bool = False):
        """One frame of a sequence; ``frame`` in the table counts the frames
        processed since construction or :meth:`reset`."""
        cols, info, tr = self._m.process_frame(as_image(image), trace, self._frame)
        self._frame += 1
        spots = table(cols, SPOT_DTYPE)
        return (spots, dict(tr, frame=info)) if trace else spots

    def reset(self) -> None:
        """Forget every track (a new sequence). The audit is kept."""
        self._m.reset()
        self._frame = 0

    def stats(self) -> Dict[str, Any]:
        """Counters of the last frame: candidates, survivors, fits, fallbacks,
        re-acquisitions, births, deaths, live tracks, background, threshold."""
        return self._m.stats()

    def predictions(self) -> List[Tuple[int, float, float]]:
        """``[(track id, x, y), ...]``: each live track's prediction for the next frame."""
        return self._m.predictions()

    def audit(self) -> AuditReport:
        """The bit-width audit of every frame since construction or
        :meth:`clear_audit` (fixed-point model only)."""
        rows, text = self._m.audit()
        return AuditReport(tuple(rows), text)

    def clear_audit(self) -> None:
        """Start a new audit."""
        self._m.clear_audit()

    def __repr__(self) -> str:
        return f"spot.fpga.Model(method={self.method!r})"


def run(frames: Any, params: Union[Params, Mapping, None] = None, *, fixed: bool = True, sequence: bool = False, **overrides: Any):
    """Run the model over ``frames`` (a 3-D array or a list of 2-D arrays).

    Returns ``(spots, audit)``: one spot table per frame, and the bit-width
    audit over all of them (``None`` for the f64 reference). ``sequence=True``
    runs the tracking sequence API, otherwise each frame is detected alone.
    """
    m = Model(params, fixed=fixed, **overrides)
    out = []
    for i, f in enumerate(as_images(frames)):
        s = m.process(f) if sequence else m.locate(f)
        if not sequence:
            s["frame"] = i
        out.append(s)
    return out, (m.audit() if fixed else None)


def audit(frames: Any, params: Union[Params, Mapping, None] = None, *, sequence: bool = False, **overrides: Any) -> AuditReport:
    """The fixed-point model's bit-width audit over ``frames`` (see :func:`run`)."""
    return run(frames, params, fixed=True, sequence=sequence, **overrides)[1]


@dataclass(frozen=True)
class CycleReport:
    """The cycle model's report (``spot_core::fpga::cycles::CycleReport``): the
    same keys, in the same units, as ``spot fpga report --json``; every
    quantity's name carries its unit."""

    width: int
    height: int
    #: Pixel-domain clock, Hz.
    clock_hz: float
    #: Pixels per clock N.
    lanes: int
    #: Fit-domain clock, Hz.
    fit_clock_hz: float
    #: Parallel fit engines.
    fit_engines: int
    #: Paper 2 eq. (20): ``W·H / (f·N)``, ms — the pixel-stream bound.
    stream_bound_ms: float
    stream_bound_fps: float
    #: Clocks per frame including blanking.
    clocks_per_frame: int
    frame_time_ms: float
    #: Pixel in → candidate decision, clocks.
    detector_latency_clocks: int
    #: The fit's clock budget: ``samples_clocks, sigma_clocks, per_pass_clocks,
    #: passes, total_clocks``.
    fit: Dict[str, int]
    fit_time_us: float
    #: Last ROI pixel → fit result, µs.
    roi_to_result_us: float
    fits_per_frame: int
    spots: int
    #: Frame rate with that load (stream or fit, whichever is slower).
    fps: float
    fit_limited: bool
    #: The core's text form.
    text: str

    def __str__(self) -> str:
        return self.text


def cycle_report(
    width: int,
    height: int,
    *,
    spots: int = 12,
    roi: Optional[int] = None,
    passes: Optional[int] = None,
    **cycle_params: Any,
) -> CycleReport:
    """Latency and frame rate of the FPGA datapath for a ``width × height``
    frame with ``spots`` fits per frame of a ``roi × roi`` window and
    ``passes`` fit passes (both default to :class:`spot.FpgaParams`'
    defaults). ``cycle_params`` override the clock model (``clock_hz``,
    ``lanes``, ``h_blank``, ``v_blank``, ``fit_clock_hz``, ``fit_engines``,
    ``divider_latency`` ...; defaults in :data:`CYCLE_DEFAULTS`)."""
    defaults = PARAMS["fpga-fixed"]._defaults
    roi = defaults["roi"]["size"] if roi is None else roi
    passes = defaults["fit"]["passes"] if passes is None else passes
    d, text = _native.cycle_report(int(width), int(height), int(spots), int(roi), int(passes), list(cycle_params.items()))
    return CycleReport(text=text, **d)


def vector_preset(name: str) -> Params:
    """The parameters of a golden-vector preset: ``"default"`` or ``"paper"``."""
    return PARAMS["fpga-fixed"]._from_config(_native.vector_preset(name))


def record_vectors(frames: Any, preset: str = "default", *, sequence: bool = False) -> str:
    """Run the fixed-point model (preset ``"default"`` or ``"paper"``) over
    ``frames`` and return the golden-vector text: every event (stream clocks,
    candidates, survivors, ROI FIFO contents, fit samples, accumulators, solver
    outputs, α-β states, reported spots) in the line format of
    ``spot_core::fpga::vectors`` that an RTL test bench reads."""
    return _native.record_vectors(as_images(frames), preset, sequence)


def write_vectors(path: Union[str, os.PathLike], frames: Any, preset: str = "default", *, sequence: bool = False) -> str:
    """:func:`record_vectors` written to ``path``; returns the text."""
    text = record_vectors(frames, preset, sequence=sequence)
    with open(os.fspath(path), "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
    return text


@dataclass(frozen=True)
class VectorSet:
    """A parsed golden-vector file: its preset, input frames and summary."""

    preset: str
    #: Storage bits of the input frames (8 or 16).
    storage: int
    lanes: int
    #: The input frames, rebuilt from the ``pix`` lines.
    frames: Tuple[np.ndarray, ...]
    #: Per frame: size, mode, threshold, background, event counts, and the
    #: reported spots (``id, x_q, y_q, x, y, flags``; ``x = x_q / 2**10``).
    summary: Tuple[Dict[str, Any], ...]
    #: The text it was read from.
    text: str

    @property
    def sequence(self) -> bool:
        """Whether the vectors were recorded in sequence (tracking) mode."""
        return bool(self.summary and self.summary[0]["sequence"])


def read_vectors(path_or_text: Union[str, os.PathLike]) -> VectorSet:
    """Parse a golden-vector file (a path, or the text itself)."""
    p = os.fspath(path_or_text)
    text = p if p.startswith("spot-fpga-vectors") or "\n" in p else open(p, encoding="utf-8").read()
    info, frames = _native.parse_vectors(text)
    return VectorSet(
        preset=info["preset"],
        storage=info["storage"],
        lanes=info["lanes"],
        frames=tuple(frames),
        summary=tuple(info["frames"]),
        text=text,
    )


def replay_vectors(path_or_text: Union[str, os.PathLike, VectorSet]) -> Tuple[bool, str]:
    """Re-run the model on the inputs stored in a golden-vector file with its
    preset and mode and compare every event. Returns ``(identical, message)``;
    the message names the first differing line."""
    vs = path_or_text if isinstance(path_or_text, VectorSet) else read_vectors(path_or_text)
    lines, mismatch = _native.replay_vectors(vs.text)
    if mismatch is None:
        return True, f"{lines} lines identical"
    n, expected, got = mismatch
    return False, f"line {n} of the canonical text differs:\n  stored:   {expected}\n  produced: {got}"
