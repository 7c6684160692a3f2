"""Pinned output: the hair layers of the paper's four models and of one coat with maps, regions and
guides hash to known values.

A refactor must not change one byte of what users get. A change that alters the output on purpose
updates the hash here in the same commit and says why in its message.

The hash is of the hair layer's full text (``Sdf.Layer.ExportToString``: every prim, attribute, value
and metadata, floats at full precision), so it does not depend on the crate (``.usdc``) file version of
the installed usd-core; the direction map is hashed by its pixels as OpenImageIO reads them back.

The pinned runs are ``usdhair`` processes: the command names one OpenBLAS kernel before numpy loads
(``usd_hairfield.cli.blas_kernel_environment``), where OpenBLAS alone would pick one by the processor
(SkylakeX on AVX-512 parts, Haswell or Zen on AVX2-only ones) and the field solve's last bits would
follow it. numpy's own loops, AVX-512 or AVX2 ones by the processor, give the same bytes (checked
with its AVX-512 loops turned off). So the pins hold on every x86-64 Linux machine with AVX2, whatever
its maker. A failing pin names what it was computed with and what this machine computes with
(``usdhair --version``).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, UsdGeom

from usd_hairfield import authoring
from usd_hairfield.cli import _cpu_flags

from meshes import icosphere_arrays
from usd_scenes import define_mesh, new_stage, sphere_asset

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "paper"

PINNED_HAIR_LAYERS = {
    "kappa0_plane": "a07ff0bcda3b6c775c0ac09384fe1595f9458102d85b6ff4ef4e5df48882204a",
    "kappa1_icosphere": "e1d45b0235395be95a7d166598d5a3a46ce2bda51e2103b202fd7fcf27aa269e",
    "kappa2_sphere": "06db55aaea0e374005d8e4b6ef68601cd209aabbd7048d8f7fb65696c4fcb316",
    "kappa3_mouse": "ff78be0a612e579b5a1ea8cdc61aae2c24b46eba3781105f80f24c0928d4074d",
    "regions_maps_guides": "15d86f61e07e47b0e770da021e283ea50140eb2a11b6510a9921e09a2ad213a1",
}
#: kappa1_icosphere's hair layer under OpenBLAS's SkylakeX kernel, which a user may still name.
SKYLAKEX_ICOSPHERE = "beaa47e177531f9afa969c7ab8c240f586bcb53ffcb537e93fd78b9a8b6c4e4b"
PINNED_DIRECTION_MAP = "2fd2fe7c25af1dc8bc849abe107aa734ae0635b38a4d69089833ed42ff7a2fa4"
#: What the pins were computed with (``usdhair --version``'s second line). Another numpy or OpenBLAS
#: build may round the field solve's last bits otherwise (a BLAS kernel moved four of the pins
#: once): a failing pin names both.
PINNED_WITH = ("USD 26.11, numpy 2.4.6, scipy 1.17.1, OpenBLAS 0.3.31.188.0 (Haswell, numpy's), "
               "OpenBLAS 0.3.30 (Haswell, scipy's)")


def _usdhair(*args: str, **variables: str) -> subprocess.CompletedProcess:
    """``usdhair ARGS`` in a child, with this environment and ``variables`` added, its output kept;
    ``OPENBLAS_CORETYPE`` only if given there (the command names the kernel itself)."""
    env = {key: value for key, value in os.environ.items() if key != "OPENBLAS_CORETYPE"}
    return subprocess.run([sys.executable, "-m", "usd_hairfield.cli", *args], check=True, capture_output=True,
                          text=True, env={**env, **variables}, cwd=Path(__file__).resolve().parent.parent)


def _processed(source: Path, hair_layer: Path | None = None, **variables: str) -> Path:
    """The hair layer ``usdhair process`` writes for ``source`` (beside it unless ``hair_layer``), with
    these environment ``variables`` added."""
    hair_layer = hair_layer or source.with_suffix(".hair.usdc")
    _usdhair("process", str(source), "-o", str(hair_layer), "--quiet", **variables)
    return hair_layer


def _layer_hash(path: Path) -> str:
    return hashlib.sha256(Sdf.Layer.FindOrOpen(str(path)).ExportToString().encode()).hexdigest()


def _numerics() -> str:
    """A failing pin's message: what the pins were computed with and what the pinned runs compute
    with here (``usdhair --version``, started as they are), to tell a change of the code's output
    from a change of USD's, numpy's or OpenBLAS's."""
    return f"pinned with {PINNED_WITH}; here: {_usdhair('--version').stdout.strip().splitlines()[-1]}"


@pytest.mark.parametrize("model", ["kappa0_plane", "kappa1_icosphere", "kappa2_sphere", "kappa3_mouse"])
def test_paper_models_hair_layers_are_pinned(tmp_path, model):
    source = tmp_path / f"{model}.usda"
    shutil.copy(EXAMPLES / source.name, source)
    assert _layer_hash(_processed(source)) == PINNED_HAIR_LAYERS[model], _numerics()


def _regions_maps_guides_asset(path: Path) -> Path:
    """An icosphere with spherical UVs, a source and a sink, two regions blended over 0.2 units, a
    hair type override and a map to bake."""
    points, faces = icosphere_arrays(3, 1.0)
    stage = new_stage(path)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    prim = define_mesh(stage, "/World/Ball", points, np.full(len(faces), 3), faces.ravel())
    u = 0.5 + np.arctan2(points[:, 1], points[:, 0]) / (2 * np.pi)
    v = 0.5 + np.arcsin(np.clip(points[:, 2], -1, 1)) / np.pi
    UsdGeom.PrimvarsAPI(prim).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                            UsdGeom.Tokens.vertex).Set(np.stack([u, v], 1).astype(np.float32))
    authoring.apply_hair_field(prim, count=6000, seed=3, lift_angle=25.0, region_blend=0.2,
                               bake_direction_map=True, direction_map_resolution=64)
    north, south = int(np.argmax(points[:, 2])), int(np.argmin(points[:, 2]))
    authoring.set_vertex_constraints(prim, {north: -1.0, south: 1.0})
    centres = points[faces].mean(axis=1)
    authoring.add_region(prim, "cap", np.flatnonzero(centres[:, 2] > 0.5), 90.0)
    authoring.add_region(prim, "belt", np.flatnonzero(np.abs(centres[:, 2]) < 0.2), 30.0)
    authoring.set_hair_type(prim, "guard", fraction=0.1, length_mean=9.0)
    stage.GetRootLayer().Save()
    return path


def test_coat_with_maps_regions_and_guides_is_pinned(tmp_path):
    import OpenImageIO as oiio

    hair_layer = _processed(_regions_maps_guides_asset(tmp_path / "ball.usda"))
    layer = Sdf.Layer.FindOrOpen(str(hair_layer))
    assert layer.GetPrimAtPath("/World/Ball_hair/field"), "the guides are part of what is pinned"
    assert _layer_hash(hair_layer) == PINNED_HAIR_LAYERS["regions_maps_guides"], _numerics()
    image = oiio.ImageBuf(str(tmp_path / "textures" / "World_Ball_direction.exr"))
    pixels = np.ascontiguousarray(image.get_pixels(oiio.FLOAT), dtype=np.float32)
    assert not image.has_error and pixels.shape == (64, 64, 4)
    assert hashlib.sha256(pixels.tobytes()).hexdigest() == PINNED_DIRECTION_MAP, _numerics()


@pytest.mark.parametrize("mesh", ["kappa2_sphere", "fine_sphere"])
def test_the_bytes_do_not_depend_on_the_machines_thread_count(tmp_path, mesh):
    """The same input gives the same bytes on a laptop and on a 64-core farm node: BLAS threads
    must not change the order of any sum the field solve makes. The paper's sphere takes the
    small-mesh solve (numpy's BLAS); a sphere of 20,480 faces the sparse one, whose scipy brings
    an OpenBLAS of its own (it ran on every core once, and the field's last bits followed)."""
    if mesh == "kappa2_sphere":
        source = tmp_path / "kappa2_sphere.usda"
        shutil.copy(EXAMPLES / source.name, source)
    else:
        source = sphere_asset(tmp_path / "fine_sphere.usda", level=5, count=2000)
    written = [_processed(source, tmp_path / threads / "sphere.hair.usdc", OPENBLAS_NUM_THREADS=threads,
                          OMP_NUM_THREADS=threads).read_bytes() for threads in ("1", "3")]
    assert written[0] == written[1]


def _numpy_dispatches_avx512() -> bool:
    from numpy._core._multiarray_umath import __cpu_features__

    return bool(__cpu_features__.get("X86_V4"))


@pytest.mark.skipif(not _numpy_dispatches_avx512(), reason="numpy runs no AVX-512 loops here to turn off")
def test_the_bytes_do_not_depend_on_numpys_simd_loops(tmp_path):
    """numpy picks its ufunc loops by the processor too (AVX-512 ones here, AVX2 ones on older or
    smaller parts); with its AVX-512 loops turned off the mouse's hair layer is still the pinned one,
    as on a processor without AVX-512."""
    avx2_only = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}
    check = "from numpy._core._multiarray_umath import __cpu_features__ as f; print(f['X86_V4'])"
    assert subprocess.run([sys.executable, "-c", check], env={**os.environ, **avx2_only}, capture_output=True,
                          text=True, check=True).stdout.strip() == "False"     # the loops are off indeed
    source = tmp_path / "kappa3_mouse.usda"
    shutil.copy(EXAMPLES / source.name, source)
    hair_layer = _processed(source, **avx2_only)
    assert _layer_hash(hair_layer) == PINNED_HAIR_LAYERS["kappa3_mouse"], _numerics()


@pytest.mark.skipif(not {"avx512f", "avx512bw", "avx512dq", "avx512vl"} <= _cpu_flags(),
                    reason="OpenBLAS's SkylakeX kernel needs AVX-512")
def test_a_kernel_the_user_names_stands_and_is_why_the_command_names_one(tmp_path):
    """Under SkylakeX (what OpenBLAS picks by itself on AVX-512 parts) the icosphere's bytes are
    another known layer, not the pinned one: the command's own choice is what makes the pins hold
    everywhere, and a kernel named in the environment is used as named."""
    source = tmp_path / "kappa1_icosphere.usda"
    shutil.copy(EXAMPLES / source.name, source)
    assert _layer_hash(_processed(source, OPENBLAS_CORETYPE="SkylakeX")) == SKYLAKEX_ICOSPHERE
