"""What :func:`usd_hairfield.pipeline.process` did: the files written and the meshes groomed."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class MeshResult:
    """What happened to one groomed mesh."""

    mesh_path: str
    hair_path: str
    hairs: int
    hair_types: dict
    warnings: tuple[str, ...] = ()
    direction_map: str | None = None


@dataclass(frozen=True)
class ProcessResult:
    """The files written and the meshes groomed."""

    input_path: Path
    hair_layer: Path
    groomed_layer: Path
    meshes: tuple[MeshResult, ...] = field(default_factory=tuple)

    @property
    def hairs(self) -> int:
        return sum(m.hairs for m in self.meshes)
