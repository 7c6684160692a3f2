"""``usdhair inspect``: what a groomed file holds, for a reviewer.

Hairs per mesh, type and region; achieved against asked densities (hairs/mm²); length and width
statistics; whether the direction maps exist.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import InputError
from ..io.layers import open_stage
from ..io.map_formats import UDIM_PATTERN
from ..mesh.geometry import triangle_areas
from ..mesh.topology import build_trimesh
from ..schema import tokens


def inspect_file(path: str | os.PathLike, *, as_json: bool = False) -> str:
    """The report of :func:`inspect_stage` as text (or JSON)."""
    stage = open_stage(path)
    report = inspect_stage(stage)
    report["file"] = str(path)
    return json.dumps(report, indent=2) if as_json else format_report(report)


def inspect_stage(stage: Usd.Stage) -> dict:
    """A plain-dict report of every groomed mesh of a composed stage."""
    mm_per_unit = UsdGeom.GetStageMetersPerUnit(stage) * 1000.0
    meshes = []
    for prim in stage.Traverse(Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)):
        if not (prim.IsA(UsdGeom.Mesh) and prim.HasAPI(tokens.HAIR_FIELD_API)):
            continue
        meshes.append(_inspect_mesh(stage, prim, mm_per_unit))
    if not meshes:
        raise InputError(f"no Mesh with {tokens.HAIR_FIELD_API} on the stage")
    return {"metersPerUnit": mm_per_unit / 1000.0, "meshes": meshes}


def _inspect_mesh(stage: Usd.Stage, prim: Usd.Prim, mm_per_unit: float) -> dict:
    report = {"mesh": str(prim.GetPath()), "hairs": 0, "types": {}, "regions": [], "curves": []}
    rel = prim.GetRelationship(tokens.OUTPUT)
    targets = rel.GetTargets() if rel else []
    map_attr = prim.GetAttribute(tokens.DIRECTION_MAP)
    if map_attr and map_attr.HasAuthoredValue():
        report["directionMap"] = _direction_map(map_attr)
    if not targets:
        report["note"] = f"not processed yet (no {tokens.OUTPUT})"
        return report
    hair_type = tokens.primvar_base(tokens.HAIR_TYPE)
    hair_curves = [UsdGeom.BasisCurves(p) for p in Usd.PrimRange(stage.GetPrimAtPath(targets[0]))
                   if p.IsA(UsdGeom.BasisCurves) and UsdGeom.PrimvarsAPI(p).HasPrimvar(hair_type)]
    # The viewport proxy holds some of the same hairs again: it is reported beside the coat.
    proxies = [c for c in hair_curves if c.ComputePurpose() == UsdGeom.Tokens.proxy]
    curves = [c for c in hair_curves if c not in proxies]
    if not curves:
        report["note"] = f"{tokens.OUTPUT} has no hair curves"
        return report
    types, faces, lengths, widths = _hairs(curves, mm_per_unit)
    report["curves"] = [str(curve.GetPath()) for curve in curves]
    report["hairs"] = int(len(types))
    for name in sorted(set(types), key=lambda n: -np.count_nonzero(types == n)):
        chosen = types == name
        report["types"][str(name)] = {
            "hairs": int(chosen.sum()), "share": float(chosen.mean()),
            "length_mm": _stats(lengths[chosen]), "root_diameter_um": _stats(widths[chosen])}
    report["regions"] = _regions(prim, faces, mm_per_unit)
    if proxies:
        report["proxy"] = _proxy(proxies, len(types), float(lengths @ widths), mm_per_unit)
    count_attr = prim.GetAttribute(tokens.COUNT)
    if count_attr and (count_attr.Get() or 0) > 0:
        report["note"] = (f"{tokens.COUNT} = {count_attr.Get():,} fixes the total; the asked densities "
                          f"only set the proportions between regions")
    return report


def _direction_map(attr: Usd.Attribute) -> dict:
    """The map's asset path and whether it exists; for a ``<UDIM>`` pattern, the tiles found."""
    asset = attr.Get()
    if UDIM_PATTERN not in asset.path:
        return {"path": asset.path, "exists": bool(asset.resolvedPath) and Path(asset.resolvedPath).is_file()}
    pattern = Path(attr.GetPropertyStack(Usd.TimeCode.Default())[0].layer.ComputeAbsolutePath(asset.path))
    before, after = pattern.name.split(UDIM_PATTERN, 1)
    found = pattern.parent.glob(f"{before}[1-9][0-9][0-9][0-9]{after}") if pattern.parent.is_dir() else []
    tiles = sorted(int(p.name[len(before):len(before) + 4]) for p in found)
    return {"path": asset.path, "exists": bool(tiles), "tiles": tiles}


def _hairs(curves: list, mm_per_unit: float):
    """Every hair of ``curves``: its type, root face, length (mm) and root diameter (µm)."""
    types, faces, lengths, widths = [], [], [], []
    for curve in curves:
        primvars = UsdGeom.PrimvarsAPI(curve)
        counts = np.asarray(curve.GetCurveVertexCountsAttr().Get(), dtype=np.int64)
        points = np.asarray(curve.GetPointsAttr().Get(Usd.TimeCode.EarliestTime()), dtype=np.float64)
        width = np.asarray(curve.GetWidthsAttr().Get(Usd.TimeCode.EarliestTime()), dtype=np.float64)
        types.append(np.asarray(primvars.GetPrimvar(tokens.primvar_base(tokens.HAIR_TYPE)).ComputeFlattened(),
                                dtype=object))
        faces.append(np.asarray(primvars.GetPrimvar(tokens.primvar_base(tokens.ROOT_FACE)).ComputeFlattened(),
                                np.int64))
        starts = np.cumsum(counts) - counts
        segment = np.linalg.norm(np.diff(points, axis=0), axis=1)
        segment[starts[1:] - 1] = 0.0  # no segment between the last point of a hair and the next root
        lengths.append(np.add.reduceat(np.append(segment, 0.0), starts) if len(starts) else np.zeros(0))
        widths.append(width[starts] if len(width) == len(points) else np.full(len(counts), width[0]))
    return (np.concatenate(types), np.concatenate(faces), np.concatenate(lengths) * mm_per_unit,
            np.concatenate(widths) * mm_per_unit * 1000)


def _proxy(proxies: list, coat_hairs: int, coat_cover: float, mm_per_unit: float) -> dict:
    """The viewport proxy: its hairs, their share of the coat and how much skin it covers against it.

    ``cover`` is Σ length × root diameter of the proxy over the coat's: about 1 when the proxy's
    wider hairs cover the skin about as much as the coat.
    """
    types, _, lengths, widths = _hairs(proxies, mm_per_unit)
    return {"curves": [str(c.GetPath()) for c in proxies], "hairs": int(len(types)),
            "share": len(types) / coat_hairs if coat_hairs else 0.0,
            "cover": float(lengths @ widths) / coat_cover if coat_cover > 0 else 0.0}


def _regions(prim: Usd.Prim, root_faces: np.ndarray, mm_per_unit: float) -> list:
    mesh = UsdGeom.Mesh(prim)
    face_area = _face_areas(mesh) * mm_per_unit ** 2
    per_face = np.bincount(root_faces, minlength=len(face_area))
    in_region = np.zeros(len(face_area), dtype=bool)
    rows = []
    for subset in UsdGeom.Subset.GetGeomSubsets(UsdGeom.Imageable(prim), UsdGeom.Tokens.face,
                                                tokens.REGION_FAMILY):
        faces = np.asarray(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
        faces = faces[(faces >= 0) & (faces < len(face_area))]
        in_region[faces] = True
        attr = subset.GetPrim().GetAttribute(tokens.REGION_DENSITY)
        rows.append(_region_row(subset.GetPrim().GetName(), per_face[faces].sum(), face_area[faces].sum(),
                                attr.Get() if attr else None))
    if rows:
        rest = ~in_region
        rows.append(_region_row("(no region)", per_face[rest].sum(), face_area[rest].sum(), None))
    else:
        rows.append(_region_row("(whole mesh)", per_face.sum(), face_area.sum(), None))
    return rows


def _region_row(name, hairs, area_mm2, asked):
    achieved = float(hairs / area_mm2) if area_mm2 > 0 else 0.0
    return {"region": name, "hairs": int(hairs), "area_mm2": float(area_mm2),
            "density_per_mm2": achieved, "asked_per_mm2": None if asked is None else float(asked)}


def _face_areas(mesh: UsdGeom.Mesh) -> np.ndarray:
    points = np.asarray(mesh.GetPointsAttr().Get(Usd.TimeCode.EarliestTime()), dtype=np.float64)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(), dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64)
    trimesh = build_trimesh(points, counts, indices)
    return np.bincount(trimesh.tri_face, weights=triangle_areas(trimesh), minlength=len(counts))


def _stats(values: np.ndarray) -> dict:
    if values.size == 0:
        return {}
    return {"mean": float(values.mean()), "median": float(np.median(values)),
            "min": float(values.min()), "max": float(values.max())}


def format_report(report: dict) -> str:
    """The report as aligned text."""
    lines = [f"{report.get('file', '')}  (metersPerUnit {report['metersPerUnit']:g})"]
    for mesh in report["meshes"]:
        lines.append(f"\n{mesh['mesh']}: {mesh['hairs']:,} hairs"
                     + (f"  [{mesh['note']}]" if "note" in mesh else ""))
        if mesh["types"]:
            lines.append(f"  {'type':<10} {'hairs':>10} {'share':>7} {'length mm (mean/max)':>22} "
                         f"{'diameter µm (mean)':>19}")
            for name, row in mesh["types"].items():
                length, width = row["length_mm"], row["root_diameter_um"]
                lines.append(f"  {name:<10} {row['hairs']:>10,} {100 * row['share']:>6.1f}% "
                             f"{length['mean']:>12.2f} / {length['max']:<7.2f} {width['mean']:>19.1f}")
        if mesh["regions"]:
            lines.append(f"  {'region':<14} {'hairs':>10} {'area mm²':>12} {'hairs/mm²':>10} {'asked':>8}")
            for row in mesh["regions"]:
                asked = "" if row["asked_per_mm2"] is None else f"{row['asked_per_mm2']:.1f}"
                lines.append(f"  {row['region']:<14} {row['hairs']:>10,} {row['area_mm2']:>12.1f} "
                             f"{row['density_per_mm2']:>10.2f} {asked:>8}")
        if "proxy" in mesh:
            proxy = mesh["proxy"]
            lines.append(f"  viewport proxy: {', '.join(proxy['curves'])}, {proxy['hairs']:,} hairs "
                         f"({100 * proxy['share']:.1f}% of the coat), covering {proxy['cover']:.2f}× "
                         f"the coat's skin")
        if "directionMap" in mesh:
            tiles = mesh["directionMap"].get("tiles")
            found = "exists" if mesh["directionMap"]["exists"] else "MISSING"
            found = f"tiles {', '.join(map(str, tiles))}" if tiles else found
            lines.append(f"  direction map: {mesh['directionMap']['path']} ({found})")
    return "\n".join(lines)
