"""Characters in motion (SPEC §10): which hair moves how, and the frames of its value clips.

For each groomed mesh the pipeline asks a :class:`Motion` what to write:

* a mesh bound to a UsdSkel skeleton: its hair is bound to the same skeleton (``io.skel_hair``);
  nothing per frame is written, UsdSkel deforms the hair;
* a point cache (time-sampled ``points``), or a rig with ``bake_skinning``: the hair's points on
  every frame go to value clips (``io.clips``), frame by frame, only the frames of ``frames``;
* a static mesh whose rest pose is ``primvars:rest``: the hair is posed once, at the default time;
* anything else: static hair (nothing here).

The per-frame work is pure arrays (:func:`pose_frame`), so it runs locally or as tasks on a Dask
scheduler (:mod:`.distributed`), with the same bytes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Usd

from .distributed import LocalRunner
from ..errors import InputError
from ..io import clips
from ..io import curves as curve_io
from ..io.layers import check_writable
from ..mesh.frames import SkinBoundCurves, follow_skin, skin_frames
from ..mesh.geometry import vertex_normals
from ..mesh.read import authors_skin_binding, read_points

log = logging.getLogger("usd_hairfield")


def parse_frames(text) -> tuple[float, float] | None:
    """``"A:B"`` (or ``(A, B)``, or one frame ``"A"``) → ``(A, B)``, inclusive; None → None."""
    if text is None:
        return None
    try:
        parts = [float(v) for v in text.split(":")] if isinstance(text, str) else [float(v) for v in text]
    except (TypeError, ValueError):
        parts = []
    if len(parts) == 1:
        parts = parts * 2
    if len(parts) != 2 or not all(np.isfinite(parts)) or parts[0] > parts[1]:
        raise InputError(f"--frames must be A:B with A <= B (got {text!r})")
    return parts[0], parts[1]


@dataclass(eq=False)
class _ClippedMesh:
    """One mesh whose hair goes to clips: its rest skin, its frames and its curves' rest data."""

    prim_path: str
    rest_mesh: object
    times: tuple[float, ...]
    skin: object = None  # mesh.skel.skinning_query's answer when the rig is baked
    curves: list = field(default_factory=list)  # (path, points, counts, widths, triangle, barycentric)


class Motion:
    """Decides and writes the motion of every groomed mesh's hair (see the module docstring).

    Parameters
    ----------
    stage : the authoring stage (hair layer as edit target).
    hair_path : the hair layer being written (clips go beside it).
    frames : ``(A, B)``: compute only the clips of frames A…B; None: all of them.
    bake_skinning : write rigged hair as clips without a skel binding.
    runner : where the frame tasks run (:mod:`.distributed`; default: here, one frame at a time).
    """

    def __init__(self, stage: Usd.Stage, hair_path: Path, *, frames=None, bake_skinning: bool = False,
                 runner=None):
        self.stage, self.hair_path = stage, Path(hair_path)
        self.frames, self.bake_skinning = parse_frames(frames), bake_skinning
        self.runner = runner or LocalRunner()
        self._bindings: dict[str, object] = {}
        self._clipped: dict[str, _ClippedMesh] = {}

    # Before any work ---------------------------------------------------------------------------

    def prepare(self, jobs) -> None:
        """Read every mesh's skin binding and frames; check ``frames`` and the clip folder.

        Raises before anything is computed: bad rigs, a range outside the stage's time codes, a
        clip folder that cannot be written.
        """
        for job in jobs:
            prim = self.stage.GetPrimAtPath(job.prim_path)
            binding = _skin_binding(prim)
            for message in binding.warnings if binding else ():
                log.warning(message)
            if binding is not None and not self.bake_skinning:
                self._bindings[job.prim_path] = binding
            elif binding is not None:
                from ..mesh.skel import joint_time_samples, skinning_query

                found = skinning_query(prim)
                times = joint_time_samples(found) or self._stage_frames()
                self._clipped[job.prim_path] = _ClippedMesh(job.prim_path, job.source.mesh, times, found)
            elif job.source.point_times:
                self._clipped[job.prim_path] = _ClippedMesh(job.prim_path, job.source.mesh,
                                                            tuple(job.source.point_times))
        if self.frames is not None:
            self._check_frames()
        if self._clipped:
            check_writable(clips.clips_folder(self.hair_path) / clips.MANIFEST)

    def _stage_frames(self) -> tuple[float, ...]:
        start, end = self.stage.GetStartTimeCode(), self.stage.GetEndTimeCode()
        return tuple(float(t) for t in np.arange(np.ceil(start), np.floor(end) + 1))

    def _check_frames(self) -> None:
        first, last = self.frames
        if self.stage.HasAuthoredTimeCodeRange():
            start, end = self.stage.GetStartTimeCode(), self.stage.GetEndTimeCode()
        else:
            times = [t for mesh in self._clipped.values() for t in mesh.times]
            start, end = (min(times), max(times)) if times else (0.0, 0.0)
        if first < start or last > end:
            raise InputError(f"--frames {first:g}:{last:g} is outside the stage's time codes "
                             f"{start:g}:{end:g}")

    # While the meshes are written --------------------------------------------------------------

    def animated(self, source) -> bool:
        """:meth:`add_curves` authors the points of this mesh's hair (or its clips hold them)."""
        return source.prim_path in self._clipped or (source.uses_rest_primvar
                                                     and source.prim_path not in self._bindings)

    def add_curves(self, prim: Usd.Prim, source, curves, coat) -> None:
        """Bind, clip or pose one curves prim just defined for ``coat`` on the mesh ``source``."""
        path = source.prim_path
        if path in self._bindings:
            from ..io.skel_hair import bind_curves

            bind_curves(curves, coat, source.mesh, self._bindings[path])
        elif path in self._clipped:
            self._clipped[path].curves.append((str(curves.GetPath()), coat.points, coat.curve_vertex_counts,
                                               coat.widths, coat.root_triangle, coat.root_barycentric))
        elif source.uses_rest_primvar:  # a static mesh posed once from primvars:rest
            posed = source.mesh.with_points(read_points(prim, Usd.TimeCode.Default()))
            points = follow_skin(coat.points, coat.curve_vertex_counts,
                                 skin_frames(source.mesh, coat.root_triangle, coat.root_barycentric),
                                 skin_frames(posed, coat.root_triangle, coat.root_barycentric))
            curve_io.set_curve_points(curves, points, coat.widths)

    # After the meshes ---------------------------------------------------------------------------

    def finish(self) -> list[Path]:
        """Write the clip files of the selected frames, the manifest and the clip metadata."""
        if not self._clipped:
            return []
        for mesh in self._clipped.values():
            for path, *_ in mesh.curves:
                clips.author_clip_metadata(self.stage.GetPrimAtPath(path), self.hair_path, mesh.times)
        written = [clips.write_manifest(self.hair_path, [c[0] for m in self._clipped.values() for c in m.curves])]
        frames = sorted({t for mesh in self._clipped.values() for t in mesh.times})
        if self.frames is not None:
            frames = [t for t in frames if self.frames[0] <= t <= self.frames[1]]
        meshes = list(self._clipped.values())
        rest = [self.runner.share(_rest_pose(mesh)) for mesh in meshes]
        step = self.runner.frames_in_flight  # the skins of these frames are in memory at once
        for first in range(0, len(frames), step):
            batch = frames[first:first + step]
            tasks = [(frame, i) for frame in batch for i, mesh in enumerate(meshes) if frame in mesh.times]
            results = self.runner.map(pose_mesh, [rest[i] for _, i in tasks],
                                      [self._posed_points(meshes[i], frame) for frame, i in tasks])
            for frame in batch:
                posed = [item for (at, _), result in zip(tasks, results) if at == frame for item in result]
                written.append(clips.write_clip(self.hair_path, frame, posed))
        return written

    def _posed_points(self, mesh: _ClippedMesh, frame: float) -> np.ndarray:
        prim = self.stage.GetPrimAtPath(mesh.prim_path)
        if mesh.skin is not None:
            from ..mesh.skel import skinned_points

            return skinned_points(prim, mesh.skin, frame)
        return read_points(prim, Usd.TimeCode(frame))


def _skin_binding(prim: Usd.Prim):
    """``mesh.skel.read_skin_binding`` of a mesh that authors a binding; None at once for any other,
    without loading UsdSkel (:func:`.mesh.read.authors_skin_binding`)."""
    if not authors_skin_binding(prim):
        return None
    from ..mesh.skel import read_skin_binding

    return read_skin_binding(prim)


def _rest_pose(mesh: _ClippedMesh):
    """What posing needs of a mesh's hair at rest (plain arrays, picklable), computed once."""
    rest_normals = vertex_normals(mesh.rest_mesh)
    curves = [(path, SkinBoundCurves.at_rest(mesh.rest_mesh, points, counts, triangle, barycentric, rest_normals),
               widths) for path, points, counts, widths, triangle, barycentric in mesh.curves]
    return mesh.rest_mesh, curves


def pose_mesh(rest, points: np.ndarray) -> list:
    """One mesh's hair on one frame: ``[(curves path, points, extent), …]``.

    ``rest`` is :func:`_rest_pose`'s answer, ``points`` the mesh's points on the frame; every root
    follows the skin exactly and its hair turns with the skin's frame there (``mesh.frames.follow_skin``).
    """
    rest_mesh, curves = rest
    normals = vertex_normals(rest_mesh.with_points(points))
    out = []
    for path, bound, widths in curves:
        moved = bound.pose(points, normals)
        out.append((path, moved, np.asarray(curve_io.curves_extent(moved, widths), dtype=np.float32)))
    return out
