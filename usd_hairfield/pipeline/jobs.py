"""One groomed mesh read into a picklable job, and the job's field and coat plan.

Reading needs the USD stage; solving does not (pure arrays), so :func:`solve_job` can run in a
worker process.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom

from ..errors import HairFieldError
from ..field import FieldConstraints, TangentField, solve_field
from ..field.balance import imbalance_messages
from ..field.combs import CombProjection, with_combs
from ..field.constraints import authored_constraints
from ..groom.coat import CoatPlan, plan_coat
from ..groom.request import CoatRequest, coat_request
from ..io.density_map import painted_density_scale
from ..mesh.combs import read_combs
from ..mesh.geometry import normalize_rows
from ..mesh.read import MeshInput, find_groomed_meshes, read_mesh_input
from ..schema import tokens
from .options import ProcessOptions

log = logging.getLogger("usd_hairfield")

#: Unconstrained pieces named in a warning; the rest are counted.
NAMED_PIECES = 5


@dataclass(frozen=True, eq=False)
class MeshJob:
    """One mesh read from the stage: everything its field and coat are computed from (picklable).

    ``down`` is −upAxis in the mesh's local space, (3,) float64: the field's fallback direction.
    ``constraints`` hold the comb strokes too, laid on the skin as ``combs`` (None without strokes);
    ``warnings`` are the reading's (strokes far from the skin).
    """

    prim_path: str
    source: MeshInput
    constraints: FieldConstraints
    down: np.ndarray
    request: CoatRequest
    combs: CombProjection | None = None
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class SolvedMesh:
    """A job's field (None for ``--method wind``), its coat's plan and the warnings on the way."""

    tangent_field: TangentField | None
    plan: CoatPlan
    warnings: tuple[str, ...] = ()


def groomable_meshes(stage: Usd.Stage, input_path: Path) -> list[Usd.Prim]:
    """The meshes with HairFieldAPI that can carry hair (warning about the empty case and instances)."""
    prims = find_groomed_meshes(stage)
    if not prims:
        log.warning("%s: no Mesh with %s; the hair layer will be empty", input_path,
                    tokens.HAIR_FIELD_API)
    groomable = []
    for prim in prims:
        if prim.IsInstanceProxy():
            _skip_instance(prim)
        else:
            groomable.append(prim)
    return groomable


def read_job(prim: Usd.Prim, opts: ProcessOptions) -> MeshJob:
    """Read one groomed mesh, its constraints and its coat's request (directions made mesh-local)."""
    source = read_mesh_input(prim, rest_time=opts.rest_frame)
    down = to_mesh_local(prim, world_down(source.up_axis), source.rest_code)
    wind = down if opts.wind_direction is None else to_mesh_local(prim, opts.wind_direction, source.rest_code)
    request = coat_request(source, method=opts.method, max_hairs=opts.max_hairs, wind_direction=wind,
                           density_scale=painted_density_scale(source), down=down)
    if opts.count is not None:
        request = replace(request, count=opts.count)
    try:
        constraints, combs, warnings = with_combs(authored_constraints(source), source.mesh,
                                                  read_combs(prim, source.rest_code),
                                                  source.params.comb_weight)
    except HairFieldError as exc:
        raise exc.located(prim=str(prim.GetPath()))
    return MeshJob(str(prim.GetPath()), source, constraints, down, request, combs,
                   tuple(f"{prim.GetPath()}: {message}" for message in warnings))


def solve_job(job: MeshJob) -> SolvedMesh:
    """The field and the coat's plan of one mesh; errors name the mesh's prim."""
    warnings = list(job.warnings)
    try:
        tangent_field = (_solve_and_warn(job.source, job.constraints, job.down, warnings)
                         if job.request.method == "field" else None)
        plan = plan_coat(job.source.mesh, tangent_field, job.request)
    except HairFieldError as exc:
        raise exc.located(prim=job.prim_path)
    if plan.asked_hairs > plan.n_hairs:
        warnings.append(f"{job.prim_path}: {plan.asked_hairs:,} hairs capped at {plan.n_hairs:,} "
                        f"(--max-hairs): the density is scaled down by {plan.n_hairs / plan.asked_hairs:.3g}")
    return SolvedMesh(tangent_field, plan, tuple(warnings))


def _solve_and_warn(source: MeshInput, constraints: FieldConstraints, down: np.ndarray,
                   warnings: list) -> TangentField:
    """Solve the field; add a warning for the connected pieces without constraints."""
    mesh = source.mesh
    tangent_field = solve_field(mesh, constraints, fallback=tuple(down))
    unconstrained = tangent_field.unconstrained_components
    if unconstrained:
        if len(unconstrained) == mesh.n_components:
            message = (f"{source.prim_path}: the mesh has no constraints; hair is combed "
                       f"downwards (-{source.up_axis}, projected onto the skin)")
        else:
            message = (f"{source.prim_path}: {len(unconstrained)} of {mesh.n_components} connected "
                       f"pieces have no constraints (pieces {_pieces(mesh, unconstrained)}); their hair is "
                       f"combed downwards (-{source.up_axis}, projected onto the skin)")
        warnings.append(message)
    warnings.extend(f"{source.prim_path}: {message}" for message in imbalance_messages(mesh, constraints))
    return tangent_field


def _pieces(mesh, components) -> str:
    """Name pieces by their first point, which a user can find in a DCC."""
    named = components[:NAMED_PIECES]
    first_points = [int(np.argmax(mesh.vertex_component == c)) for c in named]
    text = ", ".join(f"#{c} (point {p})" for c, p in zip(named, first_points))
    return text + (", ..." if len(components) > NAMED_PIECES else "")


def _skip_instance(prim: Usd.Prim) -> None:
    """Meshes inside instances are skipped: USD cannot author on instance proxies."""
    root = prim
    while root and not root.IsInstance():
        root = root.GetParent()
    log.warning("%s: skipped, the mesh is inside the instance %s and USD cannot author hair on "
                "instance proxies; groom the referenced asset itself (its hair is then instanced "
                "with it) or set instanceable = false on %s", prim.GetPath(), root.GetPath(),
                root.GetPath())


def world_down(up_axis: str) -> np.ndarray:
    """The stage's down direction, −upAxis."""
    return np.array([0.0, 0.0, -1.0]) if up_axis == "Z" else np.array([0.0, -1.0, 0.0])


def to_mesh_local(prim: Usd.Prim, direction_world, time) -> np.ndarray:
    """A world-space direction in the mesh's local space, unit length."""
    world = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time)
    local = world.GetInverse().TransformDir(Gf.Vec3d(*map(float, direction_world)))
    return normalize_rows(np.array(local, dtype=np.float64)[None])[0]
