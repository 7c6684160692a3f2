"""The first day's frictions (issue 14): --count, --max-hairs, the memory message, -o checked before any
work, our own output refused, --version and -q before the command."""

import pytest

import usd_hairfield
from test_cli import files, one_line_error, run
from usd_hairfield.cli import main
from usd_scenes import read_curves, sphere_asset


def hairs(groomed):
    return len(read_curves(groomed, "/World/Ball_hair/curves")["counts"])


def test_count_overrides_the_authored_count(tmp_path):
    source = sphere_asset(tmp_path / "ball.usda", count=300)
    assert main(["process", str(source), "--count", "120", "-q"]) == 0
    assert hairs(tmp_path / "ball.groomed.usda") == 120


def test_max_hairs_caps_with_a_warning_naming_the_mesh(tmp_path, capsys):
    source = sphere_asset(tmp_path / "ball.usda", count=300)
    assert main(["process", str(source), "--max-hairs", "100", "-q"]) == 0
    warning = one_line_error(capsys.readouterr().err)
    assert warning.startswith("usdhair: warning: /World/Ball: 300 hairs capped at 100 (--max-hairs)")
    assert hairs(tmp_path / "ball.groomed.usda") == 100


def test_max_hairs_above_the_coat_changes_nothing(tmp_path, capsys):
    source = sphere_asset(tmp_path / "ball.usda", count=300)
    assert main(["process", str(source), "--max-hairs", "1000", "-q"]) == 0
    assert capsys.readouterr().err == ""
    assert hairs(tmp_path / "ball.groomed.usda") == 300


def test_the_memory_refusal_names_the_attribute_and_the_flags(tmp_path, capsys):
    source = sphere_asset(tmp_path / "ball.usda", count=60_000_000)
    assert main(["process", str(source)]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert "60,000,000 hairs" in line and "GiB" in line
    assert "hairfield:count" in line and "--max-hairs N" in line and "--count N" in line
    assert files(tmp_path) == ["ball.usda"]
    # ... and the cap makes the same coat fit.
    assert main(["process", str(source), "--max-hairs", "500", "-q"]) == 0
    assert hairs(tmp_path / "ball.groomed.usda") == 500


@pytest.mark.parametrize("flag, value, words", [("--count", "-3", "--count must be 0"),
                                                ("--max-hairs", "0", "--max-hairs must be 1")])
def test_bad_counts_are_usage_errors(tmp_path, capsys, flag, value, words):
    source = sphere_asset(tmp_path / "ball.usda", count=30)
    with pytest.raises(SystemExit) as exit_info:
        main(["process", str(source), flag, value])
    assert exit_info.value.code == 2
    assert words in capsys.readouterr().err
    assert files(tmp_path) == ["ball.usda"]


def test_the_api_refuses_bad_counts_too(tmp_path):
    source = sphere_asset(tmp_path / "ball.usda", count=30)
    with pytest.raises(usd_hairfield.InputError, match="count is negative"):
        usd_hairfield.process(source, count=-1)
    with pytest.raises(usd_hairfield.InputError, match="max_hairs must be a whole number >= 1"):
        usd_hairfield.process(source, max_hairs=0)
    assert files(tmp_path) == ["ball.usda"]


@pytest.mark.parametrize("output, words", [
    ("out", "-o names a folder; name the hair layer file in it"),
    ("out.txt", "-o must name a .usd, .usda or .usdc file, not .txt"),
    ("hair", "-o must name a .usd, .usda or .usdc file, not a name without extension"),
])
def test_a_bad_output_is_one_line_before_any_work(tmp_path, capsys, output, words):
    source = sphere_asset(tmp_path / "ball.usda", count=30)
    (tmp_path / "out").mkdir()
    assert main(["process", str(source), "-o", str(tmp_path / output)]) == 2
    line = one_line_error(capsys.readouterr().err)
    assert words in line and output in line
    assert files(tmp_path) == ["ball.usda"]


def test_processing_our_own_output_names_the_source_instead(tmp_path, capsys):
    source = sphere_asset(tmp_path / "ball.usda", count=30)
    assert main(["process", str(source), "-q"]) == 0
    written = files(tmp_path)
    for ours, kind in (("ball.groomed.usda", "groomed layer"), ("ball.hair.usdc", "hair layer")):
        assert main(["process", str(tmp_path / ours)]) == 2
        line = one_line_error(capsys.readouterr().err)
        assert f"this is a {kind} usdhair wrote" in line, line
        assert f"{tmp_path / 'ball.usda'} instead" in line, line
        assert files(tmp_path) == written


def test_a_hair_layer_alone_still_says_what_to_do(tmp_path, capsys):
    source = sphere_asset(tmp_path / "ball.usda", count=30)
    assert main(["process", str(source), "-q", "-o", str(tmp_path / "fur.hair.usdc")]) == 0
    (tmp_path / "fur.groomed.usda").unlink()
    assert main(["process", str(tmp_path / "fur.hair.usdc")]) == 2
    assert "process the file it was grown from instead" in one_line_error(capsys.readouterr().err)
    assert files(tmp_path) == ["ball.usda", "fur.hair.usdc"]


def test_version_and_quiet_before_the_command(tmp_path):
    done = run("--version")
    # The version on the first line (what the bytes depend on follows: test_cli).
    assert done.returncode == 0 and done.stdout.splitlines()[0] == f"usdhair {usd_hairfield.__version__}"
    source = sphere_asset(tmp_path / "ball.usda", count=30)
    done = run("-q", "process", source)
    assert done.returncode == 0 and done.stderr == ""
    assert files(tmp_path) == ["ball.groomed.usda", "ball.hair.usdc", "ball.usda"]
