"""The preview's output: a linear-RGB picture encoded as 8-bit sRGB and written through OpenImageIO."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from ...errors import OutputError
from ...io.atomic import atomic_path


def _srgb(linear: np.ndarray) -> np.ndarray:
    """Linear → sRGB-encoded values in [0, 1] (the standard piecewise curve), after clipping to [0, 1]."""
    linear = np.clip(linear, 0, 1)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)


def write_picture(picture: np.ndarray, output: str | os.PathLike) -> Path:
    """Write a (height, width, 3) linear-RGB picture to ``output`` (format from its extension), atomically.

    Raises
    ------
    OutputError
        OpenImageIO has no writer for the format, or writing failed (no partial file is left).
    """
    output = Path(output)
    pixels = np.round(_srgb(picture) * 255).astype(np.uint8)
    height, width = pixels.shape[:2]
    with atomic_path(output) as temporary:
        image = oiio.ImageOutput.create(str(temporary))
        if image is None:
            raise OutputError(f"OpenImageIO cannot write this format: {oiio.geterror()}", file=str(output))
        spec = oiio.ImageSpec(width, height, 3, oiio.UINT8)
        spec.attribute("oiio:ColorSpace", "sRGB")
        ok = image.open(str(temporary), spec) and image.write_image(pixels)
        error = image.geterror() if not ok or image.has_error else ""
        image.close()
        if not ok or error:
            raise OutputError(f"OpenImageIO could not write the picture: {error or 'unknown error'}",
                              file=str(output))
    return output
