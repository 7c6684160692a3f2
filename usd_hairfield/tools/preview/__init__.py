"""A quick software picture of a groomed stage: shaded meshes with their hair curves drawn over them.

Everything is numpy: the meshes are rasterised with a z-buffer and lit by a headlight (two-sided
Lambert), the hair curves are drawn as one-pixel lines through their control points (exact for
linear curves, the control hull of cubic ones: close enough for a preview), sampled once per pixel,
depth-tested against the meshes and against each other, and shaded Kajiya–Kay style, darker at the
root. Polygons are fan-triangulated and smooth-shaded. Guides (``purpose = "guide"``,
e.g. the field arrows) and invisible prims are left out (``guides=True`` draws those curves instead).
The camera looks at the stage's bounds from a three-quarter view above the front-right, honouring
the stage's up axis, or from any azimuth and elevation, or through a USD camera.

The steps, one module each: :mod:`.scene` gathers the world-space triangles and polylines,
:mod:`.camera` frames and projects them, :mod:`.raster` turns them into per-pixel hits,
:mod:`.shade` lights those hits into a linear-RGB picture and :mod:`.write` stores it through
OpenImageIO; :mod:`.render` runs the steps for :func:`render_preview`.
"""

from .render import render_preview
from .scene import COLOR_MODES

__all__ = ["render_preview", "COLOR_MODES"]
