"""``usdhair inspect``: the numbers a reviewer reads, checked against the written coat."""

import json

import numpy as np
import pytest

import usd_hairfield
from usd_hairfield.cli import main
from usd_hairfield.errors import InputError
from usd_hairfield import authoring
from usd_hairfield.tools.inspect_coat import inspect_file
from usd_scenes import define_mesh, new_stage


def test_inspect_reports_types_regions_and_densities(tmp_path, capsys):
    from meshes import icosphere_arrays

    points, faces = icosphere_arrays(3, radius=0.5)  # cm: about 3.1 cm² = 314 mm²
    stage = new_stage(tmp_path / "ball.usda")
    prim = define_mesh(stage, "/Ball", points, np.full(len(faces), 3), faces.ravel())
    authoring.apply_hair_field(prim)
    authoring.set_vertex_constraints(prim, {0: -1.0, 3: 1.0})
    top = np.flatnonzero(points[faces].mean(axis=1)[:, 2] > 0)
    authoring.add_region(prim, "top", top, 20.0)
    authoring.add_region(prim, "bottom", np.setdiff1d(np.arange(len(faces)), top), 5.0)
    stage.GetRootLayer().Save()
    result = usd_hairfield.process(tmp_path / "ball.usda")

    report = json.loads(inspect_file(result.groomed_layer, as_json=True))
    mesh = report["meshes"][0]
    assert mesh["mesh"] == "/Ball" and mesh["hairs"] == result.meshes[0].hairs
    assert sum(row["hairs"] for row in mesh["types"].values()) == mesh["hairs"]
    assert mesh["types"]["zigzag"]["share"] == pytest.approx(0.715, abs=0.005)
    assert mesh["types"]["guard"]["length_mm"]["mean"] > mesh["types"]["zigzag"]["length_mm"]["mean"]
    regions = {row["region"]: row for row in mesh["regions"]}
    assert regions["top"]["density_per_mm2"] == pytest.approx(20.0, rel=0.05)
    assert regions["bottom"]["density_per_mm2"] == pytest.approx(5.0, rel=0.05)
    assert regions["top"]["asked_per_mm2"] == 20.0

    assert main(["inspect", str(result.groomed_layer)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[2] == f"/Ball: {mesh['hairs']:,} hairs"
    rows = {line.split()[0]: line.split() for line in lines[3:]}
    for name, row in mesh["types"].items():  # the text shows the JSON's numbers, rounded
        assert rows[name][1:3] == [f"{row['hairs']:,}", f"{100 * row['share']:.1f}%"]
        assert rows[name][3] == f"{row['length_mm']['mean']:.2f}"
    assert rows["top"][1:] == [f"{regions['top']['hairs']:,}", f"{regions['top']['area_mm2']:.1f}",
                               f"{regions['top']['density_per_mm2']:.2f}", "20.0"]


def test_inspect_of_a_file_without_groomed_meshes_is_a_clear_error(tmp_path):
    stage = new_stage(tmp_path / "empty.usda")
    stage.DefinePrim("/Nothing", "Xform")
    stage.GetRootLayer().Save()
    with pytest.raises(InputError, match="no Mesh with HairFieldAPI"):
        inspect_file(tmp_path / "empty.usda")
