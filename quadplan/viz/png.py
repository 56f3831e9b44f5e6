"""A figure written as PNG straight from its Agg buffer: the same pixels and metadata as `savefig(dpi=...)`
(Pillow), at a third of the encoding cost.

Pillow's PNG encoder tries all five scanline filters on every row and keeps the best (its only mode for RGBA),
which costs ~25 ms of a run figure's ~35 ms of encoding; our figures are flat colours and thin lines, which
zlib compresses about as well unfiltered (filter 0: map1's five files 0.99 MB, 0.98 MB filtered; -10 to +20 %
each). The file is the PNG standard's minimum plus what matplotlib writes: IHDR (8-bit RGBA), tEXt Software,
pHYs (the dpi), IDAT, IEND."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from .._lazy import lazy

SIGNATURE = b"\x89PNG\r\n\x1a\n"
LEVEL = 1  # zlib level 1: ~4 x faster than the default 6, files ~1.1 x


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_bytes(rgba: np.ndarray, dpi: float, text: dict[str, str] | None = None) -> bytes:
    """An 8-bit RGBA image (h, w, 4) as PNG bytes: unfiltered rows, zlib level LEVEL, `text` as tEXt chunks
    (Latin-1 keys and values), the resolution as pHYs in pixels per metre (what Pillow writes for dpi)."""
    rgba = np.asarray(rgba)
    if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
        raise ValueError(f"an (h, w, 4) uint8 image; got {rgba.shape} {rgba.dtype}")
    h, w, _ = rgba.shape
    rows = np.zeros((h, 1 + 4 * w), np.uint8)  # each row: its filter type (0: none), then its pixels
    rows[:, 1:] = rgba.reshape(h, 4 * w)
    ppm = int(dpi / 0.0254 + 0.5)
    parts = [SIGNATURE, _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))]
    parts += [_chunk(b"tEXt", k.encode("latin-1") + b"\0" + v.encode("latin-1")) for k, v in (text or {}).items()]
    parts += [_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)), _chunk(b"IDAT", zlib.compress(rows.data, LEVEL)),
              _chunk(b"IEND", b"")]
    return b"".join(parts)


def save_png(fig, path: Path, dpi: float) -> Path:
    """Draw fig with Agg at dpi and write it as PNG (the pixels savefig(path, dpi=dpi) writes, and its
    'Software' text)."""
    mpl = lazy.matplotlib
    FigureCanvasAgg = lazy.mpl_backend_agg.FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    before = fig.dpi
    fig.dpi = dpi
    try:
        canvas.draw()
        data = png_bytes(np.asarray(canvas.buffer_rgba()), dpi,
                         {"Software": f"Matplotlib version{mpl.__version__}, https://matplotlib.org/"})
    finally:
        fig.dpi = before
    Path(path).write_bytes(data)
    return Path(path)
