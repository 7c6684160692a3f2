"""Layers usdhair wrote itself: processing one again is refused, naming the source to process instead.

A groomed layer is known by its documentation (:data:`.layers.GROOMED_DOCUMENTATION`) and sublayers
the hair layer, then the source; a hair layer (or a flattening of a groomed stage) by a mesh's
``rel hairfield:output``, which only the pipeline authors. Neither mark changes what is written.
"""

from __future__ import annotations

import os
from pathlib import Path

from pxr import Sdf

from ..errors import InputError
from ..schema import tokens
from .layers import GROOMED_DOCUMENTATION, groomed_path


def refuse_own_output(layer: Sdf.Layer, path: Path) -> None:
    """Raise :class:`InputError` when ``layer`` (at ``path``) is a layer usdhair wrote.

    The message names the file to process instead: the groomed layer's source, or for a hair layer
    the source its groomed layer beside it names.
    """
    if layer.documentation == GROOMED_DOCUMENTATION:
        source = _groomed_source(layer, path)
        raise InputError("this is a groomed layer usdhair wrote; process its source "
                         f"{source or '(the file it sublayers)'} instead", file=str(path))
    if _has_output_relationship(layer.rootPrims):
        groomed = groomed_path(path)
        source = _groomed_source(Sdf.Layer.FindOrOpen(str(groomed)), groomed) if groomed.is_file() else None
        raise InputError("this is a hair layer usdhair wrote (a mesh has hairfield:output); process "
                         f"{source or 'the file it was grown from'} instead", file=str(path))


def _groomed_source(layer: Sdf.Layer | None, path: Path) -> str | None:
    """The source a groomed layer sublayers (its last sublayer), as a path beside the caller's."""
    if layer is None or layer.documentation != GROOMED_DOCUMENTATION or not layer.subLayerPaths:
        return None
    return os.path.normpath(path.parent / layer.subLayerPaths[-1])


def _has_output_relationship(prims) -> bool:
    """Whether a prim spec among ``prims`` or below them authors ``hairfield:output`` (prims only:
    no property values are read)."""
    stack = list(prims)
    while stack:
        prim = stack.pop()
        if tokens.OUTPUT in prim.relationships:
            return True
        stack.extend(prim.nameChildren)
    return False
