"""Counts per hair type and region, achieved densities and lengths: what a reviewer checks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .coat import Coat, CoatPlan

#: The key of hairs outside every region.
NO_REGION = "(no region)"


@dataclass(frozen=True)
class CoatSummary:
    """Attributes
    ----------
    total : number of hairs.
    per_type : type name → number of hairs.
    share : type name → fraction of all hairs.
    mean_length_mm : type name → mean curve length in mm (when lengths were given).
    per_region : region name (or ``NO_REGION``) → number of hairs.
    density : region name → achieved hairs/mm² (when areas were given).
    """

    total: int
    per_type: dict
    share: dict
    mean_length_mm: dict
    per_region: dict
    density: dict

    def lines(self) -> list[str]:
        """Human-readable lines, one per type and one per region."""
        out = [f"{self.total:,} hairs"]
        for name, count in self.per_type.items():
            length = self.mean_length_mm.get(name)
            out.append(f"  type {name}: {count:,} ({100 * self.share[name]:.1f} %)"
                       + (f", mean length {length:.2f} mm" if length is not None else ""))
        for name, count in self.per_region.items():
            rate = self.density.get(name)
            out.append(f"  region {name}: {count:,}"
                       + (f", {rate:.1f} hairs/mm²" if rate is not None else ""))
        return out


def curve_lengths(points: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """(h,) polyline lengths (units of ``points``) of curves with ``counts`` points each."""
    points = np.asarray(points, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.int64)
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    ends = np.cumsum(counts)
    last = np.zeros(len(points), dtype=bool)
    last[ends[ends > 0] - 1] = True
    seg = np.where(last[:-1], 0.0, seg)             # the jump from one curve's tip to the next root
    owner = np.repeat(np.arange(len(counts)), counts)[:-1]
    return np.bincount(owner, weights=seg, minlength=len(counts))


def summarize(type_names, type_id, *, lengths_mm=None, region_names=(), region_id=None,
              region_area_mm2=None) -> CoatSummary:
    """Summary from plain per-hair arrays (as read back from a written coat).

    Parameters
    ----------
    type_names : T names; type_id : (h,) int.
    lengths_mm : (h,) curve lengths in mm, optional.
    region_names : R names; region_id : (h,) int, -1 outside regions, optional.
    region_area_mm2 : (R + 1,) region areas in mm², the last outside any region, optional.
    """
    type_id = np.asarray(type_id, dtype=np.int64)
    total = len(type_id)
    counts = np.bincount(type_id, minlength=len(type_names))
    per_type = {name: int(c) for name, c in zip(type_names, counts)}
    share = {name: (c / total if total else 0.0) for name, c in per_type.items()}
    mean_length = {}
    if lengths_mm is not None:
        sums = np.bincount(type_id, weights=np.asarray(lengths_mm, dtype=np.float64),
                           minlength=len(type_names))
        mean_length = {name: float(s / c) for name, s, c in zip(type_names, sums, counts) if c}
    per_region, density = {}, {}
    if region_id is not None:
        names = tuple(region_names) + (NO_REGION,)
        slot = np.where(np.asarray(region_id) >= 0, region_id, len(region_names))
        in_region = np.bincount(slot, minlength=len(names))
        per_region = {name: int(c) for name, c in zip(names, in_region)}
        if region_area_mm2 is not None:
            density = {name: float(c / a) for name, c, a in zip(names, in_region, region_area_mm2) if a > 0}
    return CoatSummary(total, per_type, share, mean_length, per_region, density)


def summarize_coat(coat: Coat, plan: CoatPlan) -> CoatSummary:
    """Summary of a grown coat (or chunk) of a plan, densities against the plan's region areas."""
    lengths = curve_lengths(coat.points, coat.curve_vertex_counts) * plan.request.mm_per_unit
    return summarize(coat.type_names, coat.type_id, lengths_mm=lengths, region_names=coat.region_names,
                     region_id=coat.region_id, region_area_mm2=plan.region_area_mm2)
