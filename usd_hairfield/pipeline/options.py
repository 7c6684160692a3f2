"""How to process a file: the options of :func:`usd_hairfield.pipeline.process`."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ProcessOptions:
    """How to process a file (the ``usdhair process`` flags).

    Attributes
    ----------
    bake_maps : bake direction maps for every mesh with ``primvars:st`` (else only where
        ``hairfield:bakeDirectionMap`` is on).
    map_format : ``exr``, ``png`` or ``tif``.
    make_tx : also write a mip-mapped ``.tx`` of every direction map (OpenImageIO's make_texture).
    method : ``field`` (the paper's method) or ``wind`` (its control experiment).
    count : hairs per mesh, overriding every mesh's ``hairfield:count`` (0 = density × area);
        None = as authored.
    max_hairs : cap every mesh's coat at this many hairs (its density scaled down, with a warning).
    rest_frame : time code of the rest pose for deforming meshes.
    wind_direction : world-space direction of the ``wind`` method (default: down, −upAxis).
    jobs : worker processes for the fields and the hair (0 = one per core, at most
        :data:`usd_hairfield.pipeline.parallel.MAX_AUTO_JOBS`); the output is the same for any
        value. The default is 1: on two cores, shipping grown chunks back from workers costs about
        what it saves (``benchmarks/RESULTS.md``); more meshes or more cores gain more.
    progress : show a progress display on a terminal.
    frames : ``"A:B"`` or ``(A, B)``: write only the value clips of frames A…B (inclusive) of moving
        hair; the hair and groomed layers are the same whichever frames are computed (SPEC §10).
    bake_skinning : write the hair of UsdSkel-rigged meshes as value clips, without a skel binding.
    scheduler : address of a running Dask distributed scheduler: the meshes' fields and plans, the
        coats' chunks and the frames' hair run there as tasks (same bytes as a local run); None
        runs here.
    """

    bake_maps: bool = False
    map_format: str = "exr"
    make_tx: bool = False
    method: str = "field"
    count: int | None = None
    max_hairs: int | None = None
    rest_frame: float | None = None
    wind_direction: tuple | None = None
    jobs: int = 1
    progress: bool = False
    frames: str | tuple | None = None
    bake_skinning: bool = False
    scheduler: str | None = None
