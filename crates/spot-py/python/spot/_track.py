"""Multi-frame tracking: :class:`Tracker`, :func:`track`, :class:`TrackerParams`.

A thin layer over the Rust core's ``spot_core::track::Tracker``: the first
frame is searched whole and every spot starts a track; later frames are
searched inside paper 1's predicted ROI (grown to cover each track's own
prediction), detections are associated to tracks after estimating the motion
common to all of them, and when the ROI missed or cut a spot the whole frame is
searched again *in the same frame* (``reacquired``). With ``fpga`` /
``fpga-fixed`` paper 2's own streaming α-β tracker runs instead. Results are
bit-identical to ``spot detect --track``.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Any, List, Mapping, Optional, Tuple, Union

import numpy as np

from . import _native
from ._arrays import SPOT_DTYPE, as_image, as_images, table
from ._params import Params, _diff, _leaves, flatten_overrides, params_class, resolve

__all__ = ["Tracker", "TrackerParams", "TrackedFrame", "track", "TRACK_DTYPE"]

#: The fields of :attr:`Tracker.tracks`: stable ``id``, last position ``x, y``
#: (px), velocity ``vx, vy`` (px per frame), ``radius`` (px, NaN if the method
#: gives none), consecutive frames ``missed`` and ``age`` in frames.
TRACK_DTYPE = np.dtype(
    [
        ("id", "<u4"),
        ("x", "<f8"),
        ("y", "<f8"),
        ("vx", "<f8"),
        ("vy", "<f8"),
        ("radius", "<f8"),
        ("missed", "<u4"),
        ("age", "<u4"),
    ]
)

_DEFAULT = _native.TrackerConfig.default()


class TrackerParams(Params):
    """Placeholder docstring, replaced below from the core's defaults."""

    __slots__ = ()
    method = "tracker"
    description = "the multi-frame tracker"
    _defaults = _DEFAULT.tree()

    def __init__(self, **overrides: Any) -> None:
        config = _DEFAULT
        if overrides:
            config = config.with_overrides(flatten_overrides(config.tree(), overrides))
        self._set_config(config)

    @classmethod
    def paper_exact(cls) -> "TrackerParams":
        """Paper 1's bare predictor (``TrackerParams::paper_exact()``): the printed
        box (eq. 17, Δ = 100 px), no growth to cover each track's prediction, no
        re-acquisition — what the box misses is lost."""
        return cls._from_config(_native.TrackerConfig.paper_exact())

    @classmethod
    def from_dict(cls, d: Mapping) -> "TrackerParams":
        """From a (partial) nested dict; keys left out keep their defaults,
        unknown keys raise :class:`spot.UnknownParameterError`."""
        if not isinstance(d, Mapping):
            raise TypeError(f"from_dict expects a dict, got {type(d).__name__}")
        return cls(**dict(d))

    def to_json(self, indent: bool = True) -> str:
        """The parameters as JSON (the tree; its dotted keys are what ``spot detect
        --track-set KEY=VALUE`` takes)."""
        return self._config.to_json(indent)

    def __reduce__(self):
        return (_rebuild, (self.to_dict(),))

    def __str__(self) -> str:
        lines = super().__str__().splitlines()
        lines[0] = "TrackerParams (* = changed from the default)"
        return "\n".join(lines)


def _rebuild(tree: dict) -> TrackerParams:
    return TrackerParams.from_dict(tree)


def _finish_tracker_params() -> None:
    defaults = TrackerParams._defaults
    paper = _native.TrackerConfig.paper_exact().tree()
    paper_diff = _diff(defaults, paper)
    changed = ", ".join(k for k, _ in _leaves(paper_diff)) if isinstance(paper_diff, dict) else ""
    fields = "\n".join(f"    {k} = {v!r}" for k, v in _leaves(defaults))
    TrackerParams.__doc__ = (
        "Parameters of the multi-frame tracker (the core's ``TrackerParams``).\n\n"
        "Keyword-only, mirroring the Rust struct field by field; the defaults below are\n"
        "read from the core (``TrackerParams::default()``). ``roi`` is paper 1's ROI model\n"
        "(eqs. 16–19: expansion Δ, px), ``gate`` the association distance (px),\n"
        "``max_missed`` the frames a track may coast before it is dropped, ``reacquire``\n"
        "the same-frame full search when the ROI missed or cut a spot, ``cover_predictions``\n"
        "the growth of the paper's box to cover every track's prediction. Units and the\n"
        "paper's equations are documented on the Rust struct (``cargo doc -p spot-core``).\n"
        + (f"``paper_exact()`` differs from the defaults in: {changed}.\n" if changed else "")
        + f"\nFields (dotted keys and defaults):\n\n{fields}\n"
    )
    params = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_ONLY)]
    params += [inspect.Parameter(k, inspect.Parameter.KEYWORD_ONLY, default=v) for k, v in defaults.items()]
    params.append(inspect.Parameter("overrides", inspect.Parameter.VAR_KEYWORD))
    TrackerParams.__init__.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    TrackerParams.__init__.__doc__ = (
        "Keyword-only; every field defaults to the core's value. ``roi`` takes a dict\n"
        "(merged into the defaults); ``**overrides`` takes dotted keys (``\"roi.expansion\"`` or ``roi__expansion``)."
    )
    TrackerParams.__module__ = "spot"


_finish_tracker_params()


def _tracker_params(tracker: Union[TrackerParams, Mapping, None]) -> TrackerParams:
    if tracker is None:
        return TrackerParams()
    if isinstance(tracker, TrackerParams):
        return tracker
    if isinstance(tracker, Mapping):
        return TrackerParams.from_dict(tracker)
    raise TypeError(f"tracker must be a spot.TrackerParams, a dict or None, not {type(tracker).__name__}")


@dataclass(frozen=True)
class TrackedFrame:
    """What the tracker reports for one frame.

    ``spots`` is a :data:`spot.SPOT_DTYPE` table whose ``id`` is the **stable
    track id** (never reused until :meth:`Tracker.reset`), ``predicted_x/y`` the
    track's own prediction (NaN for a newborn track) and, on the FPGA path,
    ``filtered_x/y`` the α-β filtered position; ``frame`` is the frame's index in
    the sequence.
    """

    #: Index of the frame in the sequence (0 after a reset).
    frame: int
    #: The spots (:data:`spot.SPOT_DTYPE`, ``id`` = track id).
    spots: np.ndarray = field(repr=False)
    #: The ROI searched first, ``(x, y, width, height)``; ``None`` = the whole frame.
    roi: Optional[Tuple[int, int, int, int]]
    #: Whether the ROI missed or cut a spot and the whole frame was searched again.
    reacquired: bool
    #: Ids of the tracks started in this frame.
    born: List[int]
    #: Ids of the tracks dropped in this frame.
    lost: List[int]
    #: Frame size, background level and noise estimate of the method.
    info: dict = field(repr=False)
    #: With ``trace=True``: the intermediate products (as in :func:`spot.detect`),
    #: ``rois_predicted`` the ROI searched first, ``rois_measured`` eq. (18)'s box.
    trace: Optional[dict] = field(default=None, repr=False)

    @property
    def ids(self) -> np.ndarray:
        """The track ids of :attr:`spots`."""
        return self.spots["id"]

    def __len__(self) -> int:
        return len(self.spots)


def _frame(result: tuple) -> TrackedFrame:
    cols, info, tr, born, lost, frame = result
    spots = table(cols, SPOT_DTYPE)
    trace = None
    if tr is not None:
        trace = dict(tr)
        trace["frame"] = info
    roi = info.get("roi")
    return TrackedFrame(
        frame=int(frame),
        spots=spots,
        roi=tuple(roi) if roi is not None else None,
        reacquired=bool(info.get("reacquired")),
        born=list(born),
        lost=list(lost),
        info=dict(info),
        trace=trace,
    )


class Tracker:
    """Tracks spots across the frames of a sequence, with stable ids.

    ``Tracker(method="adaptive", params=None, *, tracker=None, **overrides)``:
    ``method``, ``params`` and ``**overrides`` choose and tune the locator
    exactly as in :func:`spot.detect`; ``tracker`` is a
    :class:`spot.TrackerParams` (or a dict of its fields; ``None`` = the core's
    defaults, :meth:`TrackerParams.paper_exact` = paper 1's bare predictor).

    Feed frames in order with :meth:`update`; :attr:`predicted_roi` is the box
    the next frame will be searched in, :attr:`tracks` the live tracks. A frame
    of a different size than the previous one starts a new sequence. The GIL is
    released while Rust works; calls from several threads are serialised (a
    sequence has an order).

    >>> import spot
    >>> frames, truth = spot.simulate("paper1-discs", seed=3, frames=3)
    >>> t = spot.Tracker("adaptive")
    >>> first = t.update(frames[0])
    >>> first.roi is None and len(first.born) == len(first.spots)
    True
    """

    def __init__(
        self,
        method: Optional[str] = None,
        params: Union[Params, Mapping, None] = None,
        *,
        tracker: Union[TrackerParams, Mapping, None] = None,
        **overrides: Any,
    ) -> None:
        self._config = resolve(method, params, overrides)
        self._tracker_params = _tracker_params(tracker)
        self._t = _native.Tracker(self._config, self._tracker_params._config)

    @property
    def method(self) -> str:
        """The locator's method name."""
        return self._t.method

    @property
    def params(self) -> Params:
        """The locator's parameters (a copy)."""
        return params_class(self._config.method)._from_config(self._config)

    @property
    def tracker_params(self) -> TrackerParams:
        """The tracker's parameters."""
        return self._tracker_params

    def update(self, frame: Any, *, trace: bool = False) -> TrackedFrame:
        """Process the next frame of the sequence (a 2-D ``uint8``/``uint16`` array,
        read in place as in :func:`spot.detect`) and return its
        :class:`TrackedFrame`."""
        return _frame(self._t.update(as_image(frame, "frame"), trace))

    @property
    def predicted_roi(self) -> Optional[Tuple[int, int, int, int]]:
        """The ROI the next :meth:`update` will search, ``(x, y, width, height)`` in
        frame pixels; ``None`` = the whole frame (before the first frame, after a
        reset or a frame without spots)."""
        return self._t.predicted_roi()

    @property
    def tracks(self) -> np.ndarray:
        """The live tracks after the last update (:data:`spot.TRACK_DTYPE`)."""
        cols = self._t.tracks()
        out = np.empty(len(cols["id"]), dtype=TRACK_DTYPE)
        for name in TRACK_DTYPE.names:
            out[name] = cols[name]
        return out

    @property
    def frames(self) -> int:
        """Frames processed since the tracker was made or reset."""
        return self._t.frames

    def reset(self) -> None:
        """Forget every track and the ROI state: a new sequence, ids restart at 0."""
        self._t.reset()

    def __repr__(self) -> str:
        return f"Tracker(method={self.method!r}, frames={self.frames}, tracks={len(self._t.tracks()['id'])})"


def track(
    frames: Any,
    method: Optional[str] = None,
    params: Union[Params, Mapping, None] = None,
    *,
    tracker: Union[TrackerParams, Mapping, None] = None,
    trace: bool = False,
    **overrides: Any,
) -> List[TrackedFrame]:
    """Track spots through a sequence: one :class:`TrackedFrame` per frame.

    ``frames`` is a 3-D array ``(frame, height, width)`` or a list/tuple of 2-D
    arrays (the whole sequence runs in Rust in one call, the GIL released), or
    any other iterable of 2-D arrays, e.g. a generator reading files (processed
    one at a time as it yields). ``method``, ``params``, ``**overrides`` as in
    :func:`spot.detect`, ``tracker`` as in :class:`Tracker`.

    All spots of the sequence as one table: ``numpy.concatenate([f.spots for f
    in result])`` (``frame`` = index, ``id`` = track id), ready for
    :func:`spot.evaluate`.
    """
    if isinstance(frames, (np.ndarray, list, tuple)):
        images = as_images(frames)
        config = resolve(method, params, overrides)
        tp = _tracker_params(tracker)
        return [_frame(r) for r in _native.track_frames(images, config, tp._config, trace)]
    t = Tracker(method, params, tracker=tracker, **overrides)
    try:
        it = iter(frames)
    except TypeError:
        from .errors import DtypeError

        raise DtypeError(f"frames must be a 3-D array or an iterable of 2-D arrays, got {type(frames).__name__}") from None
    return [t.update(f, trace=trace) for f in it]
