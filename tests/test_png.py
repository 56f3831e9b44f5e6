"""viz.png: a figure written straight from its Agg buffer is the PNG that savefig writes, pixel for pixel, with
the same metadata; checked by decoding both with Pillow (an independent PNG reader)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from quadplan.viz.png import png_bytes, save_png


def test_bytes_decode_to_the_image_and_its_metadata():
    rgba = np.random.default_rng(0).integers(0, 256, (37, 53, 4), dtype=np.uint8)  # odd sizes, random pixels
    im = Image.open(io.BytesIO(png_bytes(rgba, 120, {"Software": "test é"})))
    assert im.mode == "RGBA" and im.size == (53, 37)
    assert np.array_equal(np.asarray(im), rgba)
    assert im.info["Software"] == "test é"
    assert im.info["dpi"] == pytest.approx((120, 120), abs=0.02)  # pixels per metre, rounded (as Pillow writes)


def test_refuses_what_is_not_8_bit_rgba():
    with pytest.raises(ValueError, match="uint8"):
        png_bytes(np.zeros((4, 4, 3), np.uint8), 100)
    with pytest.raises(ValueError, match="uint8"):
        png_bytes(np.zeros((4, 4, 4), np.float64), 100)


def test_a_figure_is_what_savefig_writes(tmp_path):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1, 2], [0, 1, 0.5], label="line")
    ax.vlines([0.5, 1.5], 0, 1, transform=ax.get_xaxis_transform(), colors="0.85")
    ax.set_title("title")
    ax.legend()
    ref = io.BytesIO()
    fig.savefig(ref, format="png", dpi=120)
    save_png(fig, tmp_path / "f.png", 120)
    assert fig.dpi == 100  # restored
    plt.close(fig)
    a, b = Image.open(ref), Image.open(tmp_path / "f.png")
    assert a.size == b.size == (360, 240)
    assert np.array_equal(np.asarray(a), np.asarray(b))
    assert a.info == b.info  # Software and dpi
