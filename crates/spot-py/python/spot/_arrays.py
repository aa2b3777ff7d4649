"""numpy dtypes of spot's tables, input checks, and table building."""

from __future__ import annotations

import enum
import sys
from typing import Any, Dict, List

import numpy as np

from . import _native
from .errors import DtypeError, ShapeError

__all__ = ["SPOT_DTYPE", "TRUTH_DTYPE", "Flags", "as_image"]

#: The fields of a spot table, as returned by :func:`spot.detect`. ``frame`` is
#: the index of the frame in its list (0 for a single image), ``id`` the index
#: in the frame after sorting (or a stable track id from a tracker);
#: ``flux_err``, ``sigma_x``/``sigma_y`` and the ``predicted_*``/``filtered_*``
#: positions are NaN where the method has none; ``model`` names the model the
#: position comes from (``gaussian``, ``gaussian-group``, ``clipped-disc``,
#: ``circle``, ``centroid``, ``quadratic``). The same columns as ``spot detect``'s CSV
#: (without ``file``).
SPOT_DTYPE = np.dtype(
    [
        ("frame", "<i8"),
        ("id", "<u4"),
        ("x", "<f8"),
        ("y", "<f8"),
        ("radius", "<f8"),
        ("peak", "<f8"),
        ("flux", "<f8"),
        ("flux_err", "<f8"),
        ("sigma_x", "<f8"),
        ("sigma_y", "<f8"),
        ("flags", "<u4"),
        ("method", "<U10"),
        ("model", "<U14"),
        ("predicted_x", "<f8"),
        ("predicted_y", "<f8"),
        ("filtered_x", "<f8"),
        ("filtered_y", "<f8"),
    ]
)

#: The fields of a ground-truth table (the columns of ``truth.csv``), as
#: returned by :func:`spot.simulate`.
TRUTH_DTYPE = np.dtype(
    [
        ("frame", "<i8"),
        ("id", "<u4"),
        ("x", "<f8"),
        ("y", "<f8"),
        ("amplitude", "<f8"),
        ("profile", "<U10"),
        ("sigma", "<f8"),
        ("diameter", "<f8"),
        ("edge_sigma", "<f8"),
        ("flux", "<f8"),
        ("saturated", "?"),
        ("crlb_x", "<f8"),
        ("crlb_y", "<f8"),
    ]
)


def _flags_enum() -> type:
    members = {name.upper(): bit for bit, name in _native.flag_names()}
    cls = enum.IntFlag("Flags", members)
    cls.__doc__ = (
        "Quality flags of a spot (the ``flags`` field), a bit set read from the core: "
        + ", ".join(f"``{n}``" for n in members)
        + ". Test with ``spots['flags'] & spot.Flags.SATURATED``."
    )
    cls.__module__ = "spot"
    return cls


Flags = _flags_enum()


def table(columns: Dict[str, Any], dtype: np.dtype) -> np.ndarray:
    """A structured array from a dict of columns."""
    n = len(columns["x"])
    out = np.empty(n, dtype=dtype)
    for name in dtype.names:
        out[name] = columns[name]
    return out


_ACCEPTED = "uint8 or uint16"


def as_image(image: Any, what: str = "image") -> np.ndarray:
    """Checks (and if it must, converts) one 2-D frame; never copies a native
    ``uint8``/``uint16`` array (the native layer decides whether its layout can be
    used in place)."""
    if not isinstance(image, np.ndarray):
        if hasattr(image, "__array__") or hasattr(image, "__array_interface__"):
            image = np.asarray(image)
        else:
            raise DtypeError(
                f"{what} must be a 2-D numpy array of dtype {_ACCEPTED}, got {type(image).__name__}"
            )
    if image.ndim != 2:
        hint = (
            " (a stack of frames? pass a list, e.g. list(stack), or use spot.track)"
            if image.ndim == 3 and image.shape[-1] not in (3, 4)
            else " (a colour image? convert it to grey first)"
            if image.ndim == 3
            else ""
        )
        raise ShapeError(f"{what} must be 2-D (height, width), got shape {image.shape}{hint}")
    dt = image.dtype
    if dt.kind == "u" and dt.itemsize in (1, 2):
        if dt.itemsize == 2 and not dt.isnative:
            # A byte-swapped buffer cannot be read in place.
            image = image.astype(np.uint16)
        return image
    raise DtypeError(
        f"{what} has dtype {dt}; spot takes {_ACCEPTED} pixels. "
        + (
            "Convert after checking the range, e.g. np.clip(a, 0, 65535).astype(np.uint16)."
            if dt.kind in "iuf"
            else ""
        )
    )


def as_images(images: Any, what: str = "frames") -> List[np.ndarray]:
    """A list of frames from a list/tuple/iterable of 2-D arrays or a 3-D array."""
    if isinstance(images, np.ndarray):
        if images.ndim != 3:
            raise ShapeError(f"{what} must be a 3-D array (frame, height, width) or a list of 2-D arrays, got shape {images.shape}")
        return [as_image(images[i], f"{what}[{i}]") for i in range(images.shape[0])]
    try:
        it = iter(images)
    except TypeError:
        raise DtypeError(f"{what} must be a 3-D array or an iterable of 2-D arrays, got {type(images).__name__}") from None
    return [as_image(im, f"{what}[{i}]") for i, im in enumerate(it)]


def is_little_endian() -> bool:
    return sys.byteorder == "little"
