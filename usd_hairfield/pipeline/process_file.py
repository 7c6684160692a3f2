"""``process()``: the stages run in order on one file, each mesh's result handed to ``io`` to author."""

from __future__ import annotations

import logging
import os
from pathlib import Path

from ..errors import HairFieldError, InputError
from ..groom.proxy import ProxyGatherer
from ..groom.request import METHODS
from ..io import layers
from ..io.provenance import refuse_own_output
from ..io.hair_prim import DirectionMapRequest, MeshHair, author_hair, chunk_ranges
from ..progress import Progress
from . import distributed
from ..schema import rules
from .jobs import MeshJob, SolvedMesh, groomable_meshes, read_job, solve_job
from .memory import release_free_memory
from .motion import Motion
from .options import ProcessOptions
from .parallel import grow_chunks, parallel_map, worker_count
from .results import MeshResult, ProcessResult

log = logging.getLogger("usd_hairfield")


def process(input_path: str | os.PathLike, hair_layer: str | os.PathLike | None = None,
            **options) -> ProcessResult:
    """Grow hair on every mesh with HairFieldAPI in ``input_path``; write the hair and groomed layers.

    Parameters
    ----------
    input_path : the shot or asset (any USD format). Never modified.
    hair_layer : the hair layer to write (default ``<stem>.hair.usdc`` beside the input).
    **options : the fields of :class:`ProcessOptions`.

    Raises
    ------
    HairFieldError
        With file, prim and problem; nothing is written then.
    """
    opts = ProcessOptions(**options)
    if opts.method not in METHODS:
        raise InputError(f"unknown method {opts.method!r} (use {' or '.join(map(repr, METHODS))})")
    if opts.jobs < 0:
        raise InputError(f"jobs must be 0 (one per core) or more (got {opts.jobs})")
    if opts.count is not None:
        rules.FIELD_SETTINGS["count"].check(opts.count, "count", error=InputError)
    if opts.max_hairs is not None and not (isinstance(opts.max_hairs, int) and opts.max_hairs >= 1):
        raise InputError(f"max_hairs must be a whole number >= 1 (got {opts.max_hairs!r})")
    jobs = worker_count(opts.jobs)
    input_path = Path(input_path)
    hair_path, groomed_path = layers.output_paths(input_path, hair_layer)
    input_layer = layers.open_input(input_path)
    refuse_own_output(input_layer, input_path)
    layers.check_writable(hair_path)
    stage, hair = layers.authoring_stage(input_layer)
    new_files: list[Path] = []
    tasks = distributed.runner(opts.scheduler)  # an unreachable scheduler fails here, before any work
    try:
        mesh_jobs = [read_job(prim, opts) for prim in groomable_meshes(stage, input_path)]
        motion = Motion(stage, hair_path, frames=opts.frames, bake_skinning=opts.bake_skinning,
                        runner=tasks)
        motion.prepare(mesh_jobs)
        solved = (tasks.map(solve_job, mesh_jobs) if opts.scheduler
                  else parallel_map(solve_job, mesh_jobs, jobs))
        # The planning's temporaries go back to the system only before a coat of several chunks:
        # a single chunk's growth reuses those pages at once, where handing them back made it
        # fault them in again (the mouse: 8k of its 66k page faults).
        if any(len(chunk_ranges(mesh.plan.n_hairs)) > 1 for mesh in solved):
            release_free_memory()
        results = []
        with Progress(sum(mesh.plan.n_hairs for mesh in solved) or 1, "usdhair: grooming",
                      enabled=opts.progress) as bar:
            for job in mesh_jobs:
                # Only the growing chunks hold the mesh's plan from here: it goes once the last
                # has grown, before that chunk is written.
                mesh = solved.pop(0)
                hairs, warnings = int(mesh.plan.n_hairs), mesh.warnings
                for message in warnings:
                    log.warning(message)
                mesh_hair = _mesh_hair(job, mesh, opts, jobs, hair_path, bar, tasks if opts.scheduler else None)
                del mesh
                authored = author_hair(stage, mesh_hair, motion)
                new_files.extend(authored.new_files)
                for message in authored.warnings:
                    log.warning(message)
                results.append(MeshResult(job.prim_path, authored.xform_path, hairs, authored.hairs_per_type,
                                          warnings + authored.warnings, authored.direction_map))
        motion.finish()
        layers.save_layers(hair, input_path, hair_path, groomed_path)
    except BaseException as exc:
        for written in new_files:  # an error leaves no new file behind
            written.unlink(missing_ok=True)
        if isinstance(exc, HairFieldError):
            raise exc.located(file=str(input_path))
        raise
    finally:
        tasks.close()
    return ProcessResult(input_path, hair_path, groomed_path, tuple(results))


def _mesh_hair(job: MeshJob, mesh: SolvedMesh, opts: ProcessOptions, jobs: int, hair_path: Path,
               bar: Progress, runner) -> MeshHair:
    """What ``io`` authors for one mesh: its coat grown lazily, chunk by chunk, as it is written (on
    ``runner``'s workers when there is one), and its proxy's hairs taken from each chunk on the way
    (never grown twice, and the coat is never whole in memory)."""
    plan = mesh.plan
    ranges = chunk_ranges(plan.n_hairs)
    coats = grow_chunks(job.source.mesh, mesh.tangent_field, plan, [(a, b) for _, a, b in ranges], jobs,
                        runner)
    gatherer = ProxyGatherer(plan.proxy_index, plan.n_hairs)
    bake = opts.bake_maps or job.source.params.bake_direction_map
    direction_map = DirectionMapRequest(hair_path.parent, opts.map_format, opts.make_tx) if bake else None
    return MeshHair(job.source, job.constraints, mesh.tangent_field, _advancing(coats, ranges, bar, gatherer),
                    direction_map, gatherer.proxy if plan.proxy_index is not None else None,
                    job.combs.paths if job.combs else ())


def _advancing(coats, ranges: list, bar: Progress, gatherer: ProxyGatherer):
    """``(curves prim name, coat)`` of every chunk; the proxy takes its hairs from each, and the
    progress display advances once one is written."""
    for coat, (name, start, stop) in zip(coats, ranges):
        gatherer.take(coat, start)
        yield name, coat
        del coat                                        # written: the next chunk may reuse its memory
        release_free_memory()
        bar.advance(stop - start)
