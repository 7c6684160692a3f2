"""The command line: exit codes, one-line errors, nothing written on failure (SPEC §7; issue #4)."""

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, UsdGeom

from usd_hairfield.cli import main
from usd_hairfield.schema.plugin import plugin_path
from usd_hairfield import authoring
from usd_scenes import define_mesh, new_stage, read_curves, sphere_asset

ROOT = Path(__file__).resolve().parents[1]


def usdhair_command():
    """The installed console script when there is one (CI installs the package), else the module."""
    script = Path(sys.executable).with_name("usdhair")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "usd_hairfield.cli"]


def run(*args, **kwargs):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(usdhair_command() + [str(a) for a in args], capture_output=True, text=True,
                          env=env, timeout=300, **kwargs)


def files(folder):
    return sorted(p.name for p in Path(folder).rglob("*") if p.is_file())


def one_line_error(capsys_or_text):
    text = capsys_or_text.strip().splitlines()
    assert len(text) == 1, text
    assert "Traceback" not in text[0]
    return text[0]


def test_process_through_the_installed_entry_point(tmp_path):
    source = sphere_asset(tmp_path / "ball.usda", count=300)
    done = run("process", source, "-o", tmp_path / "out" / "ball.hair.usdc", "--quiet")
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # --quiet: no progress, no informational lines, no warnings here
    assert files(tmp_path / "out") == ["ball.groomed.usda", "ball.hair.usdc"]
    assert len(read_curves(tmp_path / "out" / "ball.groomed.usda", "/World/Ball_hair/curves")["counts"]) == 300


def test_the_command_ends_with_main_status_and_every_line_said(tmp_path):
    """The command ends the process at once after :func:`main` (no heap teardown): its exit status
    is still main's, and what it printed into a pipe (block-buffered) and logged still arrives."""
    env = {key: value for key, value in os.environ.items() if key != "PYTHONUNBUFFERED"}
    env["PYTHONPATH"] = str(ROOT)

    def command(*args):
        return subprocess.run(usdhair_command() + [str(a) for a in args], capture_output=True, text=True,
                              env=env, timeout=300)

    source = sphere_asset(tmp_path / "ball.usda", count=300)
    done = command("process", source, "-o", tmp_path / "ball.hair.usdc")
    assert done.returncode == 0, done.stderr
    assert done.stderr.rstrip().splitlines()[-1].startswith("usdhair: wrote ")   # the last log line
    assert (tmp_path / "ball.groomed.usda").is_file()
    done = command("plugin-path")
    assert done.returncode == 0 and Path(done.stdout.strip()) == plugin_path()
    done = command("process", tmp_path / "nope.usda")
    assert done.returncode == 2 and "no such file" in done.stderr


def test_help_and_plugin_path(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    assert "process" in capsys.readouterr().out
    assert main(["plugin-path"]) == 0
    folder = Path(capsys.readouterr().out.strip())
    assert folder == plugin_path() and (folder / "plugInfo.json").is_file()


def test_bad_usage_exits_2():
    with pytest.raises(SystemExit) as exit_info:
        main(["process"])
    assert exit_info.value.code == 2
    with pytest.raises(SystemExit) as exit_info:
        main(["process", "x.usda", "--jobs", "-1"])
    assert exit_info.value.code == 2


def test_missing_file(tmp_path, capsys):
    assert main(["process", str(tmp_path / "nope.usda")]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "nope.usda" in line and "no such file" in line
    assert files(tmp_path) == []


def test_a_file_that_is_not_usd(tmp_path, capsys):
    bogus = tmp_path / "notes.usda"
    bogus.write_text("this is not a USD layer\n")
    assert main(["process", str(bogus)]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "notes.usda" in line and "not a readable USD file" in line
    assert files(tmp_path) == ["notes.usda"]


def grid_asset(path, *, nx=6, ny=6, constrain=True, **settings):
    """A quad grid ``/Grid`` in the XZ plane (Y up) with an edge constraint along +X."""
    xs, zs = np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0), indexing="xy")
    points = np.stack([xs.ravel(), np.zeros(xs.size), -zs.ravel()], 1)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    v0 = (j * (nx + 1) + i).ravel()
    quads = np.stack([v0, v0 + 1, v0 + nx + 2, v0 + nx + 1], 1)
    stage = new_stage(path)
    prim = define_mesh(stage, "/Grid", points, np.full(len(quads), 4), quads.ravel())
    stage.SetDefaultPrim(prim)
    authoring.apply_hair_field(prim, count=settings.pop("count", 200), **settings)
    if constrain:
        authoring.set_edge_constraints(prim, [((0, 1), 1.0), ((1, 2), 1.0)])
    return stage, prim


@pytest.mark.parametrize("break_it, expected", [
    (lambda prim: prim.GetAttribute("primvars:hairfield:vertexConstraint").Set([1.0, 2.0]),
     "primvars:hairfield:vertexConstraint has 2 values"),
    (lambda prim: UsdGeom.PrimvarsAPI(prim).CreatePrimvar(
        "hairfield:density", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.constant).Set([-3.0]),
     "negative densities"),
    (lambda prim: UsdGeom.Mesh(prim).GetPointsAttr().Set(
        [(float("nan"), 0, 0)] + [tuple(p) for p in UsdGeom.Mesh(prim).GetPointsAttr().Get()][1:]),
     "non-finite"),
    (lambda prim: (UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Set([]),
                   UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Set([])),
     "the mesh is empty"),
    (lambda prim: (UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Set([3, 3, 3]),
                   UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Set([0, 1, 7, 1, 0, 8, 0, 1, 9])),
     "non-manifold edge between points 0 and 1"),
])
def test_invalid_input_exits_2_naming_file_prim_and_problem(tmp_path, capsys, break_it, expected):
    stage, prim = grid_asset(tmp_path / "grid.usda")
    authoring.set_vertex_constraints(prim, {0: -1.0})
    break_it(prim)
    stage.GetRootLayer().Save()
    before = hashlib.sha256((tmp_path / "grid.usda").read_bytes()).hexdigest()
    assert main(["process", str(tmp_path / "grid.usda")]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "grid.usda" in line and "/Grid" in line and expected in line, line
    assert files(tmp_path) == ["grid.usda"]
    assert hashlib.sha256((tmp_path / "grid.usda").read_bytes()).hexdigest() == before


def test_zero_area_and_duplicate_faces_give_a_finite_coat(tmp_path):
    stage, prim = grid_asset(tmp_path / "grid.usda")
    mesh = UsdGeom.Mesh(prim)
    points = list(mesh.GetPointsAttr().Get())
    collapsed = len(points)
    points += [points[0], points[0], points[0]]  # a zero-area triangle on three coincident points
    mesh.GetPointsAttr().Set(points)
    counts = list(mesh.GetFaceVertexCountsAttr().Get()) + [4, 3]
    indices = list(mesh.GetFaceVertexIndicesAttr().Get())
    mesh.GetFaceVertexCountsAttr().Set(counts)
    mesh.GetFaceVertexIndicesAttr().Set(indices + indices[:4] + [collapsed, collapsed + 1, collapsed + 2])
    authoring.set_edge_constraints(prim, [((0, 1), 1.0)])
    stage.GetRootLayer().Save()
    assert main(["process", str(tmp_path / "grid.usda"), "--quiet"]) == 0
    data = read_curves(tmp_path / "grid.groomed.usda", "/Grid_hair/curves")
    assert np.isfinite(data["points"]).all()
    assert np.isfinite(data["hairfield:rootDirection"].astype(float)).all()
    assert not np.isin(data["hairfield:rootFace"], [len(counts) - 1]).any()  # none on the zero-area face


def test_a_mesh_without_constraints_warns_and_falls_back_to_combing_down(tmp_path, capsys):
    stage, prim = grid_asset(tmp_path / "flat.usda", constrain=False)
    # tilt the grid so "down" has a component along the skin
    UsdGeom.Xformable(prim).AddRotateXOp().Set(-60.0)
    stage.GetRootLayer().Save()
    assert main(["process", str(tmp_path / "flat.usda")]) == 0
    err = capsys.readouterr().err
    assert "/Grid" in err and "no constraints" in err and "usdhair: warning: " in err
    data = read_curves(tmp_path / "flat.groomed.usda", "/Grid_hair/curves")
    directions = data["hairfield:rootDirection"].astype(float)
    # down (−Y world) in the grid's local space, projected onto the grid (normal +Y local)
    local_down = np.array([0.0, -np.cos(np.radians(60)), -np.sin(np.radians(60))])
    expected = local_down - local_down[1] * np.array([0, 1.0, 0])
    expected /= np.linalg.norm(expected)
    assert np.allclose(directions, expected, atol=1e-4)


def test_an_unconstrained_piece_is_named_in_the_warning(tmp_path, capsys):
    stage, prim = grid_asset(tmp_path / "two.usda")
    mesh = UsdGeom.Mesh(prim)
    points = np.asarray(mesh.GetPointsAttr().Get())
    n = len(points)
    mesh.GetPointsAttr().Set(np.concatenate([points, points[:3] + [0, 5, 0]]).astype(np.float32))
    mesh.GetFaceVertexCountsAttr().Set(list(mesh.GetFaceVertexCountsAttr().Get()) + [3])
    mesh.GetFaceVertexIndicesAttr().Set(list(mesh.GetFaceVertexIndicesAttr().Get()) + [n, n + 1, n + 2])
    authoring.set_edge_constraints(prim, [((0, 1), 1.0)])
    stage.GetRootLayer().Save()
    assert main(["process", str(tmp_path / "two.usda")]) == 0
    err = capsys.readouterr().err
    assert "/Grid" in err and "1 of 2 connected pieces have no constraints" in err
    assert f"point {n}" in err


def test_an_unwritable_output_folder(tmp_path, capsys):
    source = sphere_asset(tmp_path / "ball.usda", count=100)
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["process", str(source), "-o", str(blocker / "sub" / "ball.hair.usdc")]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "cannot write" in line
    assert files(tmp_path) == ["ball.usda", "file"]


def test_ctrl_c_in_a_large_run_leaves_no_file(tmp_path):
    source = sphere_asset(tmp_path / "ball.usda", count=3_000_000)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen(usdhair_command() + ["process", str(source)], env=env,
                             stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    time.sleep(2.5)
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=120)
    if child.returncode == 0:
        pytest.skip("the run finished before the interrupt (a fast machine); nothing to check")
    assert child.returncode == 130
    assert "interrupted" in err and "Traceback" not in err
    assert files(tmp_path) == ["ball.usda"]


def test_the_command_names_one_blas_kernel_on_x86_64_with_avx2_unless_the_user_did():
    from usd_hairfield.cli import blas_kernel_environment

    avx2 = frozenset({"sse4_2", "avx", "avx2", "fma", "avx512f"})
    assert blas_kernel_environment({}, "x86_64", avx2) == {"OPENBLAS_CORETYPE": "Haswell"}
    assert blas_kernel_environment({"OPENBLAS_CORETYPE": "Zen"}, "x86_64", avx2) == {}
    assert blas_kernel_environment({}, "x86_64", frozenset({"sse4_2", "avx"})) == {}    # no AVX2: its own pick
    assert blas_kernel_environment({}, "aarch64", avx2) == {}


def test_version_names_what_the_bytes_depend_on_and_the_kernel_named_is_the_one_openblas_loads():
    """``usdhair --version`` (a fresh process, started as the command is) says, after the version, USD,
    numpy, scipy and every OpenBLAS loaded with its kernel; the command's choice is made before numpy
    loads, so OpenBLAS runs the kernel named."""
    import platform

    from usd_hairfield.cli import _cpu_flags, blas_kernel_environment

    env = {key: value for key, value in os.environ.items() if key != "OPENBLAS_CORETYPE"}
    done = subprocess.run(usdhair_command() + ["--version"], env={**env, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    numerics = done.stdout.strip().splitlines()[1]       # the version is the first (test_cli_outputs)
    assert numerics.startswith("USD ") and f"numpy {np.__version__}" in numerics and ", scipy " in numerics
    named = blas_kernel_environment({}, platform.machine(), _cpu_flags()).get("OPENBLAS_CORETYPE")
    loaded = [part.split("(")[1].split(",")[0] for part in numerics.split("OpenBLAS ")[1:]]
    if not named or not loaded:
        pytest.skip("not x86-64 Linux with AVX2, or numpy's BLAS is not OpenBLAS: nothing is named")
    assert set(loaded) == {named}
