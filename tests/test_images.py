"""The runtime's own EXR and PNG writers, read back by OpenEXR / OpenImageIO and Pillow."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest
from PIL import Image

from runtime import images


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_exr_round_trip_through_openimageio(tmp_path, channels):
    rng = np.random.default_rng(channels)
    pixels = rng.normal(size=(7, 5, channels)).astype(np.float32) * 100.0
    pixels[0, 0, 0] = np.nan
    path = tmp_path / "image.exr"
    images.write_image(path, images.exr_bytes(pixels))
    reader = oiio.ImageInput.open(str(path))
    assert reader is not None, oiio.geterror()
    spec = reader.spec()
    back = reader.read_image(format="float")
    reader.close()
    assert (spec.width, spec.height, spec.nchannels) == (5, 7, channels)
    # OIIO returns channels in the file's (alphabetical) order; map back by name.
    names = list(spec.channelnames)
    expected_names = images._CHANNEL_NAMES[channels]
    reordered = np.stack([back[:, :, names.index(n)] for n in expected_names], axis=2)
    np.testing.assert_array_equal(reordered, pixels)


def test_exr_reads_with_openexr_too(tmp_path):
    import OpenEXR

    pixels = np.arange(24, dtype=np.float32).reshape(2, 4, 3)
    path = tmp_path / "rgb.exr"
    images.write_image(path, images.exr_bytes(pixels))
    with OpenEXR.File(str(path)) as exr:
        rgb = exr.channels()["RGB"].pixels
    np.testing.assert_array_equal(rgb, pixels)


@pytest.mark.parametrize("shape", [(6, 9), (6, 9, 3), (6, 9, 4)])
def test_png_round_trip_through_pillow(tmp_path, shape):
    pixels = np.random.default_rng(1).integers(0, 256, size=shape, dtype=np.uint8)
    path = tmp_path / "image.png"
    images.write_image(path, images.png_bytes(pixels))
    np.testing.assert_array_equal(np.asarray(Image.open(path)), pixels)


def test_srgb_encoding_matches_the_standard_curve():
    linear = np.array([0.0, 0.0031308, 0.18, 0.5, 1.0, 2.0])
    encoded = images.linear_to_srgb8(linear)
    # 0.0031308 is the knee (0.04045 encoded); 18 % grey encodes to 0.461 (118 of 255).
    assert encoded.tolist() == [0, 10, 118, 188, 255, 255]


def test_a_texture_with_alpha_keeps_its_stored_colour(tmp_path):
    """PNG colour is unassociated: reading must not premultiply it by alpha (a half-transparent
    texel keeps its RGB)."""
    from PIL import Image

    from bake.images import read_texture

    pixels = np.zeros((3, 5, 4), np.uint8)
    pixels[...] = (200, 100, 50, 128)
    pixels[0, 0, 3] = 0
    Image.fromarray(pixels, "RGBA").save(tmp_path / "alpha.png")
    np.testing.assert_array_equal(read_texture(tmp_path / "alpha.png", "alpha.png"), pixels)
