"""Output file names and atomic writing (SPEC §5, §7)."""

from pathlib import Path

import pytest

from usd_hairfield.errors import InputError
from usd_hairfield.io.atomic import atomic_path
from usd_hairfield.io.layers import output_paths


def test_default_outputs_lie_beside_the_input(tmp_path):
    hair, groomed = output_paths(tmp_path / "shot.usda")
    assert hair == tmp_path / "shot.hair.usdc"
    assert groomed == tmp_path / "shot.groomed.usda"


@pytest.mark.parametrize("hair_name, groomed_name", [
    ("out/shot.hair.usdc", "out/shot.groomed.usda"),
    ("out/fur.usdc", "out/fur.groomed.usda"),
    ("out/fur.hair.usda", "out/fur.groomed.usda"),
])
def test_groomed_layer_is_named_after_the_hair_layer(tmp_path, hair_name, groomed_name):
    hair, groomed = output_paths(tmp_path / "shot.usda", tmp_path / hair_name)
    assert hair == tmp_path / hair_name
    assert groomed == tmp_path / groomed_name


def test_an_output_that_would_overwrite_the_input_is_refused(tmp_path):
    with pytest.raises(InputError, match="overwrite the input"):
        output_paths(tmp_path / "shot.usdc", tmp_path / "shot.usdc")
    with pytest.raises(InputError, match="overwrite the input"):
        output_paths(tmp_path / "x.groomed.usda", tmp_path / "x.hair.usdc")


def test_atomic_path_leaves_the_old_file_when_the_writer_fails(tmp_path):
    final = tmp_path / "layer.usda"
    final.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(final) as temporary:
            assert temporary.parent == tmp_path and temporary.suffix == ".usda"
            temporary.write_text("half")
            raise KeyboardInterrupt
    assert final.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["layer.usda"]


def test_atomic_path_replaces_on_success_with_shareable_permissions(tmp_path):
    final = tmp_path / "sub" / "layer.usda"
    with atomic_path(final) as temporary:
        Path(temporary).write_text("new")
    assert final.read_text() == "new"
    assert final.stat().st_mode & 0o044  # readable by group/others (mkstemp alone gives 0600)
    assert sorted(p.name for p in final.parent.iterdir()) == ["layer.usda"]
