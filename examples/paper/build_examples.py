"""Build the four test models of Bong & Bangay as USD assets: plane κ0, icosphere κ1, sphere κ2, mouse κ3.

Every model has exactly the paper's simplex counts (Table 1, as a triangle mesh), its hair count from
Table 2 in ``hairfield:count`` and the constraints the paper describes (its Figure 3): edge constraints on
the plane, vortices (face constraints) on the icosphere, a source and a sink at the poles of the sphere,
and on the mouse a source at the nose, a sink at the tail and the five body regions of its Figure 2 with
the densities of Claxton (1967). All four are Y-up, in centimetres (``metersPerUnit = 0.01``); the plane
and the two spheres are sized so that their hair count gives about the mouse's 60 hairs/mm².

The script is deterministic: running it again writes the same bytes. Usage::

    python examples/paper/build_examples.py [OUTPUT_DIR]     # default: beside this script
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.spatial import ConvexHull, cKDTree

if __name__ == "__main__" and __package__ is None:  # run as a script from a checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

# The package registers its schemas with USD on import: before pxr builds its schema registry.
from usd_hairfield import authoring  # noqa: E402
from usd_hairfield.schema import tokens  # noqa: E402
from pxr import Sdf, Usd, UsdGeom, Vt  # noqa: E402

METERS_PER_UNIT = 0.01

#: Table 1 (vertices, edges, triangles) and Table 2 (hairs) of the paper, per file.
MODELS = {
    "kappa0_plane.usda": {"simplices": (4, 5, 2), "hairs": 5_766},
    "kappa1_icosphere.usda": {"simplices": (42, 120, 80), "hairs": 76_800},
    "kappa2_sphere.usda": {"simplices": (482, 1_440, 960), "hairs": 121_152},
    "kappa3_mouse.usda": {"simplices": (846, 2_532, 1_688), "hairs": 224_339},
}

#: Hair densities of the mouse's body regions, hairs/mm², Claxton (1967) as quoted by the paper.
MOUSE_REGION_DENSITY = {"neck": 73.8, "shoulder": 69.6, "back": 63.2, "legs": 61.5, "belly": 59.6}

SKIN_GREY = (0.62, 0.6, 0.58)
MOUSE_SKIN = (0.86, 0.66, 0.62)


# Geometry ----------------------------------------------------------------------------------------

def outward(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Wind every triangle of a surface that is star-shaped about the origin so its normal points out.

    Parameters
    ----------
    points : (n, 3) float array. triangles : (m, 3) int array.

    Returns
    -------
    (m, 3) int64 array, right-handed with ``(p1 - p0) × (p2 - p0)`` pointing away from the origin.
    """
    p = points[triangles]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    inward = np.einsum("ij,ij->i", normal, p.sum(axis=1)) < 0
    triangles = np.array(triangles, dtype=np.int64)
    triangles[inward] = triangles[inward][:, [0, 2, 1]]
    return triangles


def sphere_hull(directions: np.ndarray) -> np.ndarray:
    """(m, 3) outward triangles of the convex hull of unit vectors (every one becomes a vertex)."""
    return outward(directions, ConvexHull(directions).simplices)


def plane() -> tuple[np.ndarray, np.ndarray]:
    """κ0: a 1 × 1 cm square in the XZ plane, facing +Y, split along its 0–2 diagonal."""
    points = np.array([[-0.5, 0, 0.5], [0.5, 0, 0.5], [0.5, 0, -0.5], [-0.5, 0, -0.5]])
    return points, np.array([[0, 1, 2], [0, 2, 3]])


def icosphere(radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """κ1: an icosahedron subdivided once (42 points, 80 triangles), one face centred on each Y pole.

    Parameters
    ----------
    radius : scene units (cm).
    """
    golden = (1 + 5 ** 0.5) / 2
    corners = np.array([[-1, golden, 0], [1, golden, 0], [-1, -golden, 0], [1, -golden, 0],
                        [0, -1, golden], [0, 1, golden], [0, -1, -golden], [0, 1, -golden],
                        [golden, 0, -1], [golden, 0, 1], [-golden, 0, -1], [-golden, 0, 1]], float)
    corners /= np.linalg.norm(corners, axis=1, keepdims=True)
    faces = sphere_hull(corners)
    # Turn the icosahedron so that one face's centre is the +Y pole (and the opposite face's −Y):
    # the vortex constraints then sit on the poles of the rotation they describe.
    centre = corners[faces[0]].mean(axis=0)
    corners = corners @ _rotation_onto(centre / np.linalg.norm(centre), np.array([0.0, 1.0, 0.0])).T

    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique_edges, edge_of = np.unique(edges, axis=0, return_inverse=True)
    midpoints = corners[unique_edges].mean(axis=1)
    points = np.concatenate([corners, midpoints])
    points *= radius / np.linalg.norm(points, axis=1, keepdims=True)
    m = len(corners) + edge_of.reshape(-1, 3)  # midpoint of edge k→k+1 of each face
    a, b, c = faces.T
    triangles = np.concatenate([np.stack([a, m[:, 0], m[:, 2]], 1), np.stack([m[:, 0], b, m[:, 1]], 1),
                                np.stack([m[:, 2], m[:, 1], c], 1), m])
    return points, outward(points, triangles)


def _rotation_onto(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) rotation turning unit vector ``a`` onto unit vector ``b`` (Rodrigues; a ≠ −b)."""
    v, c = np.cross(a, b), float(a @ b)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1 + c)


def uv_sphere(radius: float = 1.25, rings: int = 15, segments: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """κ2: a triangulated UV sphere, poles on ±Y: ``2 + rings·segments`` points, ``2·rings·segments`` triangles.

    The defaults give the paper's 482 points and 960 triangles with square quads at the equator.
    Point 0 is the north (+Y) pole, the last point the south pole. ``radius`` in scene units (cm).
    """
    polar = np.pi * np.arange(1, rings + 1) / (rings + 1)
    azimuth = 2 * np.pi * np.arange(segments) / segments
    polar, azimuth = np.meshgrid(polar, azimuth, indexing="ij")
    ring = np.stack([np.sin(polar) * np.cos(azimuth), np.cos(polar), -np.sin(polar) * np.sin(azimuth)], -1)
    points = radius * np.concatenate([[[0, 1, 0]], ring.reshape(-1, 3), [[0, -1, 0]]])
    south = len(points) - 1
    grid = 1 + np.arange(rings * segments).reshape(rings, segments)
    right = np.roll(grid, -1, axis=1)
    caps = [np.stack([np.zeros(segments, int), grid[0], right[0]], 1),
            np.stack([np.full(segments, south), right[-1], grid[-1]], 1)]
    a, b, c, d = grid[:-1].ravel(), grid[1:].ravel(), right[1:].ravel(), right[:-1].ravel()
    band = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return points, outward(points, np.concatenate([caps[0], band, caps[1]]))


# The mouse ---------------------------------------------------------------------------------------
#
# The body is a loft along the X axis (nose at +X, tail at −X): the sphere direction u maps to the
# axial parameter s = polar angle from +X / π and the azimuth φ about X (0 = up, ±π = belly). The
# cross-section at s is star-shaped about its centre and cross-sections are disjoint planes, so the
# smooth surface is embedded; ears and legs are bumps of the cross-section radius.

_PROFILE_S = np.array([0.0, 0.05, 0.15, 0.25, 0.33, 0.45, 0.62, 0.78, 0.87, 0.92, 1.0])
_PROFILE_HALF_HEIGHT = np.array([0.3, 0.45, 0.85, 0.98, 1.02, 1.3, 1.5, 1.35, 0.8, 0.3, 0.2])  # cm
_PROFILE_HALF_WIDTH = np.array([0.3, 0.42, 0.8, 0.92, 0.98, 1.3, 1.48, 1.3, 0.78, 0.3, 0.2])  # cm
_PROFILE_CENTRE = np.array([-0.15, -0.1, 0.1, 0.25, 0.25, 0.35, 0.4, 0.35, 0.25, 0.05, 0.05])  # cm
_NOSE_X, _LENGTH = 4.6, 10.0  # cm: nose tip to tail-stub tip, a ~9 cm body
_NOSE_CAP, _TAIL_CAP = 0.07, 0.04  # fractions of s over which the ends round off

#: (s, azimuth in radians, height cm, axial half-width in s, angular half-width in radians)
_EARS = [(0.22, 0.75, 0.95, 0.03, 0.5), (0.22, -0.75, 0.95, 0.03, 0.5)]
_LEGS = [(0.37, np.pi - 0.45, 1.0, 0.045, 0.28), (0.37, -(np.pi - 0.45), 1.0, 0.045, 0.28),
         (0.70, np.pi - 0.45, 1.1, 0.05, 0.3), (0.70, -(np.pi - 0.45), 1.1, 0.05, 0.3)]


def _bumps(s: np.ndarray, azimuth: np.ndarray, bumps, power: int) -> np.ndarray:
    """Sum of super-Gaussian bumps over (s, azimuth): height cm, shape ``exp(-(d²)^(power/2))``."""
    total = np.zeros(np.broadcast(s, azimuth).shape)
    for s0, a0, height, ws, wa in bumps:  # a handful of body parts, not mesh elements
        angle = np.angle(np.exp(1j * (azimuth - a0)))
        distance2 = ((s - s0) / ws) ** 2 + (angle / wa) ** 2
        total += height * np.exp(-distance2 ** (power / 2))
    return total


def mouse_parameters(directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axial parameter ``s`` in [0, 1] (nose → tail) and azimuth in (−π, π] (0 = up) of unit vectors."""
    s = np.arccos(np.clip(directions[:, 0], -1, 1)) / np.pi
    return s, np.arctan2(directions[:, 2], directions[:, 1])


def leg_weight(s: np.ndarray, azimuth: np.ndarray) -> np.ndarray:
    """How much of a leg there is at (s, azimuth), 0 … ~1 (1 = on a leg)."""
    return _bumps(s, azimuth, [(s0, a0, 1.0, ws, wa) for s0, a0, _, ws, wa in _LEGS], power=2)


def mouse_surface(directions: np.ndarray) -> np.ndarray:
    """Map unit vectors to the mouse's skin: (n, 3) → (n, 3) points in cm, Y up, nose at +X."""
    s, azimuth = mouse_parameters(directions)
    profile = {name: PchipInterpolator(_PROFILE_S, values)(s) for name, values in
               (("ry", _PROFILE_HALF_HEIGHT), ("rz", _PROFILE_HALF_WIDTH), ("yc", _PROFILE_CENTRE))}
    # Round caps: the radius falls like a circle's over the last stretch of each end.
    cap = (np.sqrt(1 - (1 - np.minimum(s / _NOSE_CAP, 1)) ** 2)
           * np.sqrt(1 - (1 - np.minimum((1 - s) / _TAIL_CAP, 1)) ** 2))
    cos_a, sin_a = np.cos(azimuth), np.sin(azimuth)
    ellipse = 1 / np.sqrt((cos_a / profile["ry"]) ** 2 + (sin_a / profile["rz"]) ** 2)
    belly = 1 - 0.12 * np.clip(-cos_a, 0, None) ** 2  # a flatter underside
    radius = (ellipse * belly + _bumps(s, azimuth, _EARS, power=4) + _bumps(s, azimuth, _LEGS, power=2)) * cap
    x = _NOSE_X - _LENGTH * s
    return np.stack([x, profile["yc"] + radius * cos_a, radius * sin_a], axis=1)


def fibonacci_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors: both X poles (first the +X one, last the −X one) and a Fibonacci spiral."""
    k = np.arange(1, n - 1) - 0.5
    x = 1 - 2 * k / (n - 2)
    angle = np.pi * (3 - 5 ** 0.5) * k
    r = np.sqrt(1 - x ** 2)
    return np.concatenate([[[1.0, 0, 0]], np.stack([x, r * np.cos(angle), r * np.sin(angle)], 1), [[-1.0, 0, 0]]])


def relax_on_surface(directions: np.ndarray, surface, iterations: int = 150, neighbours: int = 6) -> np.ndarray:
    """Move unit vectors so that their images under ``surface`` are evenly spaced.

    Points that are closer on the surface than the typical spacing push each other apart on the
    sphere, so points gather where the surface stretches the sphere (ears, legs, snout). The first
    and last vectors (the poles) stay put.
    """
    u = directions.copy()
    for _ in range(iterations):  # iterations of a relaxation, each vectorised over all points
        p = surface(u)
        distance, near = cKDTree(p).query(p, neighbours + 1)
        distance, near = distance[:, 1:], near[:, 1:]
        spacing = np.median(distance)
        push = np.clip(spacing / np.maximum(distance, 1e-9) - 1, 0, 1)
        step = 0.08 * np.einsum("ij,ijk->ik", push, u[:, None, :] - u[near])
        step -= np.einsum("ij,ij->i", step, u)[:, None] * u
        step[[0, -1]] = 0
        u = u + step
        u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u


def mouse(n_points: int = 846) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """κ3: a closed genus-0 mouse (body, head and snout, ears, legs, tail stub), about 10 cm long.

    Returns
    -------
    points : (n_points, 3) float, cm. Point 0 is the nose tip, the last point the tail tip.
    triangles : (2·n_points − 4, 3) int64, outward.
    directions : (n_points, 3) the unit vectors the points were lofted from (for UVs and regions).
    """
    directions = relax_on_surface(fibonacci_directions(n_points), mouse_surface)
    # The hull of unit vectors is star-shaped about the origin, so its triangulation is valid; the
    # loft keeps each triangle's orientation (checked by the tests for flips and self-intersections).
    triangles = sphere_hull(directions)
    return mouse_surface(directions), triangles, directions


def mouse_uvs(directions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(m, 3, 2) face-varying UVs: the pelt laid flat, back in the middle, seam along the belly.

    ``s`` runs around the body (0 and 1 on the belly midline, 0.5 on the spine), ``t`` from the tail
    (0) to the nose (1). Corners at the two poles take the mean ``s`` of their triangle's other corners.
    """
    axial, azimuth = mouse_parameters(directions)
    around = (azimuth[triangles] + np.pi) / (2 * np.pi)
    pole = (triangles == 0) | (triangles == len(directions) - 1)
    # A triangle over the seam has corners near 0 and near 1: move the low ones past 1.
    spread = np.where(pole, np.nan, around)
    wraps = (np.nanmax(spread, axis=1) - np.nanmin(spread, axis=1)) > 0.5
    around = np.where(wraps[:, None] & (around < 0.5), around + 1, around)
    others = np.where(pole, 0.0, around).sum(axis=1) / np.maximum((~pole).sum(axis=1), 1)
    around = np.where(pole, others[:, None], around)
    around = (around - around.min()) / (around.max() - around.min())
    return np.stack([around, 1 - axial[triangles]], axis=-1)


def mouse_regions(directions: np.ndarray, triangles: np.ndarray) -> dict[str, np.ndarray]:
    """Partition the mouse's triangles into the paper's five body regions (its Figure 2).

    Legs where a leg bump dominates; the head, ears and neck are ``neck``; behind them the upper half
    is ``shoulder`` then ``back`` (rump and tail stub included) and the lower half is ``belly``.
    Returns face indices per region name, sorted, together covering every face once.
    """
    centre = directions[triangles].mean(axis=1)
    s, a = mouse_parameters(centre / np.linalg.norm(centre, axis=1, keepdims=True))
    legs = leg_weight(s, a) > 0.3
    neck = ~legs & (s < 0.34)
    lower = np.abs(a) > np.pi / 2
    belly = ~legs & ~neck & lower
    shoulder = ~legs & ~neck & ~lower & (s < 0.5)
    back = ~legs & ~neck & ~lower & (s >= 0.5)
    masks = {"neck": neck, "shoulder": shoulder, "back": back, "legs": legs, "belly": belly}
    return {name: np.flatnonzero(mask) for name, mask in masks.items()}


# USD ---------------------------------------------------------------------------------------------

def new_asset(root_name: str, mesh_name: str, points: np.ndarray, triangles: np.ndarray,
              color) -> tuple[Usd.Stage, Usd.Prim]:
    """An in-memory Y-up, centimetre stage with ``/root_name/mesh_name``, a triangle Mesh."""
    stage = Usd.Stage.Open(Sdf.Layer.CreateAnonymous(".usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, METERS_PER_UNIT)
    root = UsdGeom.Xform.Define(stage, f"/{root_name}")
    stage.SetDefaultPrim(root.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, f"/{root_name}/{mesh_name}")
    points = np.asarray(points, dtype=np.float32)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(triangles), 3, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(triangles, np.int32).ravel()))
    mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([points.min(axis=0), points.max(axis=0)])))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # the paper's simplicial complex, as is
    mesh.CreateDisplayColorAttr(Vt.Vec3fArray.FromNumpy(np.asarray([color], np.float32)))
    return stage, mesh.GetPrim()


def build_plane() -> Usd.Stage:
    """κ0 with the paper's two edge constraints: along the front edge, against the (parallel) back one."""
    points, triangles = plane()
    stage, prim = new_asset("Plane", "Skin", points, triangles, SKIN_GREY)
    authoring.apply_hair_field(prim, preset="mouse", count=MODELS["kappa0_plane.usda"]["hairs"])
    # 0→1 runs +X, 2→3 runs −X: following the first and opposing the second combs the patch along +X.
    authoring.set_edge_constraints(prim, [((0, 1), 1.0), ((2, 3), -1.0)])
    return stage


def build_icosphere() -> Usd.Stage:
    """κ1 with two vortices: +1 on the face at the +Y pole, −1 on the one at the −Y pole.

    Seen from outside, the two turn the same way about +Y, so together they describe one spin.
    """
    points, triangles = icosphere()
    stage, prim = new_asset("Icosphere", "Skin", points, triangles, SKIN_GREY)
    authoring.apply_hair_field(prim, preset="mouse", count=MODELS["kappa1_icosphere.usda"]["hairs"])
    height = points[triangles].mean(axis=1)[:, 1]
    authoring.set_face_constraints(prim, {int(np.argmax(height)): 1.0, int(np.argmin(height)): -1.0})
    return stage


def build_sphere() -> Usd.Stage:
    """κ2 with a source at the north (+Y) pole and a sink at the south pole: combed top to bottom."""
    points, triangles = uv_sphere()
    stage, prim = new_asset("Sphere", "Skin", points, triangles, SKIN_GREY)
    authoring.apply_hair_field(prim, preset="mouse", count=MODELS["kappa2_sphere.usda"]["hairs"])
    authoring.set_vertex_constraints(prim, {0: -1.0, len(points) - 1: 1.0})
    return stage


def build_mouse() -> Usd.Stage:
    """κ3: source at the nose, sink at the tail, five regions with Claxton's densities, pelt UVs."""
    points, triangles, directions = mouse()
    stage, prim = new_asset("Mouse", "Body", points, triangles, MOUSE_SKIN)
    st = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(tokens.ST.removeprefix("primvars:"),
                                                 Sdf.ValueTypeNames.TexCoord2fArray,
                                                 UsdGeom.Tokens.faceVarying)
    st.Set(Vt.Vec2fArray.FromNumpy(mouse_uvs(directions, triangles).reshape(-1, 2).astype(np.float32)))
    authoring.apply_hair_field(prim, preset="mouse", count=MODELS["kappa3_mouse.usda"]["hairs"])
    # The skin stretches from the nose towards the tail while the hair grows (the paper, after [3]).
    authoring.set_vertex_constraints(prim, {0: -1.0, len(points) - 1: 1.0})
    for name, faces in mouse_regions(directions, triangles).items():
        authoring.add_region(prim, name, faces, MOUSE_REGION_DENSITY[name])
    return stage


BUILDERS = {"kappa0_plane.usda": build_plane, "kappa1_icosphere.usda": build_icosphere,
            "kappa2_sphere.usda": build_sphere, "kappa3_mouse.usda": build_mouse}


def build_all(output_dir: str | Path) -> list[Path]:
    """Write the four ``.usda`` files into ``output_dir``; returns their paths."""
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, build in BUILDERS.items():
        path = output_dir / name
        if not build().GetRootLayer().Export(str(path)):
            raise SystemExit(f"{path}: could not write the layer")
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("output_dir", nargs="?", default=Path(__file__).resolve().parent, type=Path,
                        help="folder for the .usda files (default: beside this script)")
    for path in build_all(parser.parse_args(argv).output_dir):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
