"""Hair density over the skin, in hairs/mm²: regions, then the density primvar, then the preset.

The hard density is linear on every triangle (its three corner values): constant on regions and for
constant/uniform primvars, interpolated for vertex and faceVarying primvars. With a region blend of
width ``w`` (scene units) the density at a point is the area-weighted mean of the hard density over
the surface within ``w / 2`` (a disk kernel), so a step between two straight region borders becomes
a smooth ramp exactly ``w`` wide centred on the border (the semicircle distribution's CDF: 50 % at
the border, 80 % a quarter of ``w`` beyond it) while the interior of each region keeps its value.
The blend smooths a varying density primvar over the same disk (a linear ramp stays as it is).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConstraintError
from ..mesh.geometry import corner_blend, triangle_areas, valid_triangles
from ..mesh.topology import TriMesh
from ..schema import rules, tokens
from .presets import preset_density
from .request import CoatRequest
from .sampling import spread, uniform_barycentric

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

#: Probes per kernel radius along a line: ~28 probes inside every kernel disk.
_PROBES_PER_RADIUS = 3.0
#: Most probes a blend may use; beyond it the probes get sparser (the ramp gets noisier, not wrong).
_MAX_PROBES = 400_000
#: Neighbouring probes considered per probe (the disk holds ~28 on average).
_KERNEL_NEIGHBOURS = 48
#: Probes whose blended densities are interpolated at a point.
_INTERPOLATION_PROBES = 4


def triangle_regions(mesh: TriMesh, request: CoatRequest) -> np.ndarray:
    """(m,) int32 index into ``request.regions`` of each triangle's region, -1 for none.

    Raises
    ------
    ConstraintError
        A region lists faces outside the mesh or has a negative density.
    """
    face_region = np.full(mesh.n_faces, -1, dtype=np.int32)
    for i, region in enumerate(request.regions):
        faces = np.asarray(region.faces, dtype=np.int64).ravel()
        if faces.size and (faces.min() < 0 or faces.max() >= mesh.n_faces):
            raise ConstraintError(f"region {region.name!r} lists faces outside 0..{mesh.n_faces - 1}")
        rules.REGION_DENSITY.check(region.density, f"{tokens.REGION_DENSITY} of region {region.name!r}")
        face_region[faces] = i
    return face_region[mesh.tri_face]


def corner_density(mesh: TriMesh, request: CoatRequest, tri_region: np.ndarray) -> np.ndarray:
    """(m, 3) hard density in hairs/mm² at the corners of every triangle.

    Raises
    ------
    ConstraintError
        The density primvar has the wrong number of values for its interpolation, or negative or
        non-finite values.
    """
    m = len(mesh.triangles)
    primvar = request.density
    if primvar is None:
        corner = np.full((m, 3), preset_density(request.preset))
    else:
        values = np.asarray(primvar.values, dtype=np.float64).ravel()
        rule = rules.PRIMVARS[tokens.DENSITY_PRIMVAR]
        problems = [rule.size_problem(len(values), primvar.interpolation,
                                      mesh.primvar_sizes[primvar.interpolation]), *rule.value_problems(values)]
        if any(problems):
            raise ConstraintError(next(p for p in problems if p))
        if primvar.interpolation == "constant":
            corner = np.full((m, 3), values[0])
        elif primvar.interpolation == "uniform":
            corner = np.repeat(values[mesh.tri_face, None], 3, axis=1)
        elif primvar.interpolation == "vertex":
            corner = values[mesh.triangles]
        else:
            corner = values[mesh.tri_corner]
    in_region = tri_region >= 0
    if in_region.any():
        region_density = np.array([r.density for r in request.regions], dtype=np.float64)
        corner[in_region] = region_density[tri_region[in_region], None]
    if request.density_scale is not None:
        scale = np.asarray(request.density_scale, dtype=np.float64)
        if scale.shape != corner.shape or not np.all(np.isfinite(scale) & (scale >= 0)):
            raise ConstraintError("the density map must give one finite factor >= 0 per triangle corner")
        corner = corner * scale
    return corner


def triangle_areas_mm2(mesh: TriMesh, mm_per_unit: float) -> np.ndarray:
    """(m,) triangle areas in mm², 0 for degenerate triangles (no hair grows there)."""
    areas = triangle_areas(mesh)
    return np.where(valid_triangles(mesh, areas), areas, 0.0) * mm_per_unit ** 2


@dataclass(frozen=True, eq=False)
class DensityField:
    """Density in hairs/mm² anywhere on the skin, hard or blended.

    Attributes
    ----------
    mesh : the triangle mesh.
    corner : (m, 3) hard density at the triangle corners.
    area_mm2 : (m,) triangle areas in mm² (0 for degenerate triangles).
    tri_region : (m,) region index of every triangle, -1 for none.
    upper : (m,) an upper bound of the (blended) density on each triangle.
    mm_per_unit : millimetres per scene unit.
    blend_radius : kernel radius in scene units (half the region blend), 0 = hard.
    """

    mesh: TriMesh
    corner: np.ndarray
    area_mm2: np.ndarray
    tri_region: np.ndarray
    upper: np.ndarray
    mm_per_unit: float = 10.0
    blend_radius: float = 0.0
    blended: np.ndarray | None = None          # (m,) bool, triangles where blending changes anything
    probe_tree: cKDTree | None = None
    probe_blended: np.ndarray | None = None    # (k,) blended density at the probes

    @property
    def uniform_per_triangle(self) -> bool:
        """Whether the density is one value on every triangle (no blend, equal corners): regions,
        constant and uniform primvars."""
        return self.probe_tree is None and bool(np.all(self.corner.min(axis=1) == self.upper))

    @property
    def expected_hairs(self) -> float:
        """The integral of the hard density over the skin (the blend keeps it within noise)."""
        return self.expected_on(slice(None))

    def expected_on(self, triangles) -> float:
        """The integral of the hard density over ``triangles`` (indices, or a slice); summed by numpy,
        not by a BLAS dot, whose last bit follows the thread count on large meshes."""
        return float(np.einsum("i,i->", self.area_mm2[triangles], self.corner[triangles].mean(axis=1)))

    def at(self, tri: np.ndarray, bary: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """(h,) density in hairs/mm² at points given by triangle, barycentric (h, 3) and position (h, 3)."""
        density = np.einsum("ij,ij->i", self.corner[tri], bary)
        if self.probe_tree is None:
            return density
        near = np.flatnonzero(self.blended[tri])
        if near.size:
            density[near] = self._kernel(positions[near], fallback=density[near])
        return density

    def _kernel(self, positions: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        # The blend is smooth over its radius and the probes are a third of it apart: inverse-square
        # distance weights of the nearest few probes' blended values resolve it (one disk mean per
        # point, 48 neighbours each, cost ten times more for the same ramp).
        k = min(_INTERPOLATION_PROBES, len(self.probe_blended))
        dist, idx = self.probe_tree.query(positions, k=k)
        dist, idx = dist.reshape(len(positions), k), idx.reshape(len(positions), k)
        w = 1.0 / np.maximum(dist, 1e-9 * self.blend_radius) ** 2
        value = (w * self.probe_blended[idx]).sum(axis=1) / w.sum(axis=1)
        return np.where(np.isfinite(value), value, fallback)


def density_field(mesh: TriMesh, request: CoatRequest, rng: np.random.Generator | None = None
                  ) -> DensityField:
    """The request's density on the mesh; ``rng`` places the blend's probes (needed when blending)."""
    tri_region = triangle_regions(mesh, request)
    corner = corner_density(mesh, request, tri_region)
    area_mm2 = triangle_areas_mm2(mesh, request.mm_per_unit)
    upper = corner.max(axis=1)
    radius = 0.5 * float(request.region_blend)
    area = area_mm2 / request.mm_per_unit ** 2
    if radius <= 0.0 or rng is None or area.sum() <= 0.0:
        return DensityField(mesh, corner, area_mm2, tri_region, upper, request.mm_per_unit)
    n_probes = int(min(_MAX_PROBES, np.ceil(area.sum() * (_PROBES_PER_RADIUS / radius) ** 2)))
    from scipy.spatial import cKDTree  # only blends need nearest-neighbour queries

    # Probes: random points standing for equal bits of area, dense enough that every kernel disk
    # holds a few dozen of them.
    ptri = np.repeat(np.arange(len(area)), spread(n_probes, area, rng))
    pbary = uniform_barycentric(rng, len(ptri))
    ppos = corner_blend(mesh, "points", np.take(mesh.triangles, ptri, axis=0), pbary)
    pdensity = np.einsum("ij,ij->i", corner[ptri], pbary)
    parea = np.full(len(ptri), area.sum() / len(ptri))
    tree = cKDTree(ppos)

    # Probes whose kernel disk sees more than one hard density lie within about a radius of a
    # border; a triangle within a few probe spacings of one of them may change by blending, and the
    # largest density those probes see bounds its blended density.
    k = min(_KERNEL_NEIGHBOURS, len(ptri))
    dist, idx = tree.query(ppos, k=k, distance_upper_bound=radius)
    dist, idx = dist.reshape(len(ptri), k), idx.reshape(len(ptri), k)
    found = np.isfinite(dist)
    neighbour = pdensity[np.where(found, idx, 0)]
    weight = np.where(found, parea[np.where(found, idx, 0)], 0.0)
    pblended = (weight * neighbour).sum(axis=1) / weight.sum(axis=1)     # each probe finds itself
    hi = np.where(found, neighbour, -np.inf).max(axis=1)
    lo = np.where(found, neighbour, np.inf).min(axis=1)
    varies = np.flatnonzero((hi - lo) > 1e-9 * np.maximum(hi, 1e-300))
    blended = np.zeros(len(area), dtype=bool)
    if len(varies):
        corners = mesh.points[mesh.triangles]
        centre = corners.mean(axis=1)
        reach = np.linalg.norm(corners - centre[:, None], axis=2).max(axis=1)
        spacing = np.sqrt(area.sum() / n_probes)
        near = min(8, len(varies))
        gap, which = cKDTree(ppos[varies]).query(centre, k=near)
        gap, which = gap.reshape(-1, near), which.reshape(-1, near)
        blended = (gap[:, 0] < reach + 3.0 * spacing) & (area > 0)
        upper = np.where(blended, np.maximum(upper, hi[varies][which].max(axis=1)), upper)
    return DensityField(mesh, corner, area_mm2, tri_region, upper, request.mm_per_unit, radius, blended,
                        tree, pblended)
