"""The exceptions spot raises.

Every error is a :class:`SpotError`. The subclasses mirror the variants of the
Rust core's ``spot_core::Error`` enum one to one (plus :class:`ShapeError`,
:class:`DtypeError` for arrays Python hands in, and :class:`InternalError`
for a bug in the native code), and each also derives from the built-in
exception a Python user would expect (``ValueError``, ``TypeError``,
``OSError`` ...), so ``except ValueError`` keeps working.

Each exception carries the core variant's fields as attributes, for example
``UnknownParameterError.valid`` (the list of valid keys) or
``InvalidParameterError.name`` / ``.value`` / ``.expected``.
"""

from __future__ import annotations

__all__ = [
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


class SpotError(Exception):
    """Base class of every exception raised by spot."""


class ImageError(SpotError, ValueError):
    """An image (array) spot cannot work on: see the subclasses."""


class EmptyImageError(ImageError):
    """An image with no pixels (a dimension of size 0). Attributes: ``width``, ``height``."""


class BufferSizeError(ImageError):
    """A pixel buffer too short for the requested shape.

    Attributes: ``width``, ``height``, ``stride``, ``len``.
    """


class RectOutOfBoundsError(ImageError):
    """A rectangle (ROI, window) that is empty or does not fit inside the image.

    Attributes: ``rect`` as ``(x, y, width, height)``, ``width``, ``height``.
    """


class ShapeError(ImageError):
    """An array of the wrong dimensionality (spot takes 2-D ``(height, width)`` frames)."""


class DtypeError(SpotError, TypeError):
    """An array of a pixel type spot cannot take: only ``uint8`` and ``uint16`` are accepted."""


class ParameterError(SpotError, ValueError):
    """A parameter problem: see the subclasses."""


class InvalidParameterError(ParameterError):
    """A parameter outside its valid range (NaN, negative, too large, wrong type ...).

    Attributes: ``name`` (the dotted key), ``value`` (as text), ``expected``.
    """


class UnknownParameterError(ParameterError, TypeError):
    """A parameter key the method does not know (like an unexpected keyword argument).

    Attributes: ``name``, ``context``, ``valid`` (every valid dotted key).
    """


class UnknownMethodError(SpotError, ValueError):
    """A method name that is not one of ``spot.METHODS``. Attributes: ``name``, ``valid``."""


class UnknownScenarioError(SpotError, ValueError):
    """A simulator scenario that does not exist. Attributes: ``name``, ``valid``."""


class UnsupportedFormatError(SpotError, ValueError):
    """A pixel format the pipelines cannot take (colour refused, float ...). Attributes: ``path``, ``what``."""


class DecodeError(SpotError, ValueError):
    """An image file that could not be decoded. Attributes: ``path``, ``detail``."""


class ParseError(SpotError, ValueError):
    """A text input (truth CSV, golden vectors, config) that could not be parsed.

    Attributes: ``what``, ``line`` (1-based, 0 when not line oriented), ``detail``.
    """


class FixedPointOverflowError(SpotError, ArithmeticError):
    """A fixed-point signal exceeded its declared width (``strict_overflow`` FPGA model).

    Attributes: ``signal``, ``value`` (raw integer), ``format`` (e.g. ``s(18,7)``).
    """


class SpotIOError(SpotError, OSError):
    """An operating-system I/O failure. Attributes: ``errno``, ``strerror``, ``filename``.

    ``str()`` is Python's ``[Errno 2] No such file or directory: '<path>'``; an
    I/O error without an OS error number reads ``<what>: '<path>'``.
    """

    def __str__(self) -> str:
        if self.errno is None and self.strerror is not None:
            if self.filename is None:
                return str(self.strerror)
            return f"{self.strerror}: {self.filename!r}"
        return super().__str__()


class InternalError(SpotError, RuntimeError):
    """A bug in spot's native code (a Rust panic, caught before it reached Python).

    Please report it with the input that caused it.
    """
