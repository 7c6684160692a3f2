"""The direction maps' file formats: their names, suffixes and file names (SPEC §6)."""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import MapError

#: File formats the baker writes, by the suffix OpenImageIO chooses the writer from.
FORMAT_SUFFIXES = {"exr": ".exr", "png": ".png", "tif": ".tif"}
_SUFFIX_FORMATS = {".exr": "exr", ".png": "png", ".tif": "tif", ".tiff": "tif"}
#: Direction maps go to this folder beside the hair layer (SPEC §5).
MAPS_FOLDER = "textures"
#: Stands for the tile number in the asset path of a UDIM mesh's maps (OIIO and USD resolve it).
UDIM_PATTERN = "<UDIM>"


def direction_map_name(mesh_prim_path: str, file_format: str | None = None, tile=None) -> str:
    """File name (under ``textures/``) of a mesh's direction map, or of one UDIM tile's.

    ``/A/B/Body`` → ``A_B_Body_direction.exr``: the prim path with ``/`` (and any character that is
    not a letter, digit, ``-`` or ``_``, e.g. variant selections) replaced by ``_``; a tile's map
    is ``A_B_Body_direction.1002.exr`` (``tile = UDIM_PATTERN`` gives the pattern of them all).

    Parameters
    ----------
    mesh_prim_path : str, the mesh's prim path.
    file_format : ``'exr'`` (default), ``'png'`` or ``'tif'``.
    tile : None for a single map, else the tile number or :data:`UDIM_PATTERN`.
    """
    fmt = check_format(file_format or "exr")
    stem = re.sub(r"[^A-Za-z0-9_-]", "_", mesh_prim_path.strip("/")) or "mesh"
    return f"{stem}_direction{'' if tile is None else f'.{tile}'}{FORMAT_SUFFIXES[fmt]}"


def check_format(file_format: str) -> str:
    """The format's canonical name (``exr``, ``png`` or ``tif``) from a name or a suffix."""
    fmt = file_format.lower().lstrip(".")
    fmt = _SUFFIX_FORMATS.get("." + fmt, fmt)
    if fmt not in FORMAT_SUFFIXES:
        raise MapError(f"unsupported direction map format {file_format!r} (use exr, png or tif)")
    return fmt


def resolve_path(path: Path, file_format: str | None) -> tuple[Path, str]:
    """``(path, format)`` of a map to write: the suffix appended when missing, checked against the format."""
    suffix = path.suffix.lower()
    if not suffix:
        fmt = check_format(file_format or "exr")
        return path.with_suffix(FORMAT_SUFFIXES[fmt]), fmt
    if suffix not in _SUFFIX_FORMATS:
        raise MapError(f"unsupported direction map suffix {path.suffix!r} (use .exr, .png or .tif)",
                       file=str(path))
    fmt = _SUFFIX_FORMATS[suffix]
    if file_format is not None and check_format(file_format) != fmt:
        raise MapError(f"file_format {file_format!r} does not match the suffix {path.suffix!r}",
                       file=str(path))
    return path, fmt
