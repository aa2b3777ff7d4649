#!/usr/bin/env python3
"""Writes the bad-input corpus of tests/bad-input/manifest.json into a directory.

    python3 scripts/make-bad-inputs.py OUTDIR

Every file is built here from a few lines of standard-library Python (zlib,
struct): no binary blobs in the repository, and each corrupt case says in its
code what is wrong with it. Deterministic: the same bytes on every run.
The Rust test (crates/spot-cli/tests/bad_inputs.rs) and the pytest file
(crates/spot-py/tests/test_bad_inputs.py) both run this script into a scratch
directory and then run the cases of the manifest against what it wrote.
Cost: well under a second, about 12 MB (the 3000 copies of one small frame
that the SIGINT case needs to still be running when the signal arrives).
"""

from __future__ import annotations

import math
import struct
import sys
import zlib
from pathlib import Path

SIZE = 32


def spot_pixels(size: int = SIZE, k: int = 0, bits: int = 8) -> list:
    """Rows of a frame with two Gaussian spots (sigma 1.5 px) on a flat 10 DN."""
    top = 200 if bits == 8 else 50000
    base = 10 if bits == 8 else 2000
    spots = [(9.3 + 0.1 * (k % 10), 10.7), (22.2, 21.4)]
    rows = []
    for y in range(size):
        row = []
        for x in range(size):
            v = base
            for cx, cy in spots:
                v += top * math.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * 1.5**2))
            row.append(min(int(v), 255 if bits == 8 else 65535))
        rows.append(row)
    return rows


def black_pixels(size: int = SIZE) -> list:
    return [[0] * size for _ in range(size)]


# ---------------------------------------------------------------- PNG


def png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png(rows: list, bits: int = 8, width: int | None = None, height: int | None = None, colour: int = 0) -> bytes:
    """A PNG (colour type 0 = grey, 2 = RGB); width/height override the IHDR only."""
    h, w = len(rows), len(rows[0])
    raw = bytearray()
    for row in rows:
        raw.append(0)  # filter: none
        for v in row:
            samples = [v] * (3 if colour == 2 else 1)
            for s in samples:
                raw += struct.pack(">H", s) if bits == 16 else bytes([s])
    ihdr = struct.pack(">IIBBBBB", width if width is not None else w, height if height is not None else h, bits, colour, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", ihdr) + png_chunk(b"IDAT", zlib.compress(bytes(raw))) + png_chunk(b"IEND", b"")


# ---------------------------------------------------------------- TIFF


def tiff_page(rows: list, bits: int, sample_format: int, next_ifd_at, data_at: int, width=None, height=None):
    """IFD entries (tag, type, count, value) and pixel bytes of one page."""
    h, w = len(rows), len(rows[0])
    if sample_format == 3:
        data = b"".join(struct.pack("<f", float(v)) for row in rows for v in row)
    elif bits == 16:
        data = b"".join(struct.pack("<H", v) for row in rows for v in row)
    else:
        data = bytes(v for row in rows for v in row)
    short, long_ = 3, 4
    entries = [
        (256, long_, 1, width if width is not None else w),  # ImageWidth
        (257, long_, 1, height if height is not None else h),  # ImageLength
        (258, short, 1, bits),  # BitsPerSample
        (259, short, 1, 1),  # Compression: none
        (262, short, 1, 1),  # Photometric: black is zero
        (273, long_, 1, data_at),  # StripOffsets
        (277, short, 1, 1),  # SamplesPerPixel
        (278, long_, 1, h),  # RowsPerStrip
        (279, long_, 1, len(data)),  # StripByteCounts
        (339, short, 1, sample_format),  # SampleFormat: 1 uint, 3 float
    ]
    return entries, data


def tiff(pages: list, bits: int = 8, sample_format: int = 1, width=None, height=None, strip_offset=None) -> bytes:
    """A little-endian baseline TIFF with one uncompressed strip per page."""
    out = bytearray(b"II*\x00" + struct.pack("<I", 8))
    for n, rows in enumerate(pages):
        ifd_at = len(out)
        entries, _ = tiff_page(rows, bits, sample_format, 0, 0, width, height)
        ifd_len = 2 + 12 * len(entries) + 4
        data_at = ifd_at + ifd_len
        entries, data = tiff_page(rows, bits, sample_format, 0, strip_offset or data_at, width, height)
        next_at = data_at + len(data) if n + 1 < len(pages) else 0
        out += struct.pack("<H", len(entries))
        for tag, kind, count, value in entries:
            packed = struct.pack("<HH", value, 0) if kind == 3 else struct.pack("<I", value)
            out += struct.pack("<HHI", tag, kind, count) + packed
        out += struct.pack("<I", next_at)
        out += data
    return bytes(out)


# ---------------------------------------------------------------- PGM, BMP


def pgm(rows: list, header: str | None = None) -> bytes:
    h, w = len(rows), len(rows[0])
    head = header if header is not None else f"P5\n{w} {h}\n255\n"
    return head.encode() + bytes(v for row in rows for v in row)


def bmp(rows: list, width=None, height=None) -> bytes:
    """A 24-bit bottom-up BMP (grey written as R = G = B)."""
    h, w = len(rows), len(rows[0])
    stride = (3 * w + 3) // 4 * 4
    pixels = bytearray()
    for row in reversed(rows):
        line = bytearray()
        for v in row:
            line += bytes([v, v, v])
        pixels += line + b"\x00" * (stride - len(line))
    info = struct.pack("<IiiHHIIiiII", 40, width if width is not None else w, height if height is not None else h, 1, 24, 0, len(pixels), 2835, 2835, 0, 0)
    head = b"BM" + struct.pack("<IHHI", 14 + len(info) + len(pixels), 0, 0, 14 + len(info))
    return head + info + bytes(pixels)


# ---------------------------------------------------------------- the corpus


def corpus() -> dict:
    """File name (relative to the output directory) -> bytes."""
    good = spot_pixels()
    good_png = png(good)
    files = {
        # baselines: the same frame in each format reads and gives two spots
        "good.png": good_png,
        "good16.png": png(spot_pixels(bits=16), bits=16),
        "good.tif": tiff([good]),
        "good.pgm": pgm(good),
        "good.bmp": bmp(good),
        "rgb.png": png(good, colour=2),  # colour: averaged to grey
        "png-bytes-named.tif": good_png,  # the content decides, not the extension
        # corrupt / truncated
        "empty.png": b"",
        "text.png": b"this is not an image\n",
        "png-signature-only.png": good_png[:8],
        "png-truncated.png": good_png[: len(good_png) // 2],
        "png-bad-crc.png": good_png[:29] + bytes([good_png[29] ^ 0xFF]) + good_png[30:],
        "png-zero-size.png": png(good, width=0, height=0),
        "png-huge-header.png": png(good, width=2**31 - 1, height=2**31 - 1),
        "tiff-truncated.tif": tiff([good])[:100],
        "tiff-strip-beyond-eof.tif": tiff([good], strip_offset=10**6),
        "tiff-huge-header.tif": tiff([good], width=2**32 - 1, height=2**32 - 1),
        "tiff-float32.tif": tiff([good], bits=32, sample_format=3),
        "tiff-multipage.tif": tiff([good, spot_pixels(k=5)]),
        "pgm-truncated.pgm": pgm(good)[:300],
        "pgm-huge-header.pgm": pgm(good, header="P5\n99999999 99999999\n255\n"),
        "pgm-maxval-zero.pgm": pgm(good, header=f"P5\n{SIZE} {SIZE}\n0\n"),
        "pgm-negative-width.pgm": pgm(good, header=f"P5\n-{SIZE} {SIZE}\n255\n"),
        "pgm-ascii.pgm": (f"P2\n{SIZE} {SIZE}\n255\n" + "\n".join(" ".join(map(str, r)) for r in good) + "\n").encode(),
        "bmp-truncated.bmp": bmp(good)[:200],
        "bmp-huge-header.bmp": bmp(good, width=2**31 - 1, height=2**31 - 1),
        "bmp-top-down.bmp": bmp([list(r) for r in reversed(good)], height=-SIZE),  # legal: negative height
    }
    # A batch with a corrupt frame among good ones.
    for k in range(4):
        files[f"batch/frame_{k}.png"] = png(spot_pixels(k=k))
    files["batch/frame_2.png"] = good_png[: len(good_png) // 3]
    # Three black frames, then two clear spots (fpga --track re-acquisition).
    for k in range(3):
        files[f"black-then-spots/f{k}.png"] = png(black_pixels())
    files["black-then-spots/f3.png"] = good_png
    # A long batch of one small frame, for the SIGINT case.
    many = pgm(spot_pixels(size=64))
    for k in range(3000):
        files[f"many/f{k:04}.pgm"] = many
    return files


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    out = Path(sys.argv[1])
    for name, data in corpus().items():
        path = out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
