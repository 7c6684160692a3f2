"""The memory estimate of a chunked coat (issue 13 item 5): plan + layer grow with the coat, the
growth's temporaries with one chunk only; a measured process stays under the estimate."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usd_hairfield.groom import budget, clearance, resolve_types
from usd_hairfield.groom.budget import (BLOCKS_AT_ONCE, CHUNK_HAIRS, bytes_per_hair, chunk_bytes,
                                        estimate_memory)
from usd_hairfield.io import hair_prim
from usd_hairfield.pipeline import parallel

MOUSE = Path(__file__).resolve().parents[1] / "examples" / "paper" / "kappa3_mouse.usda"
COUNT_LINE = "        uniform int hairfield:count = 224339\n"


def test_the_estimate_knows_the_pipelines_chunks_and_blocks():
    # The groom stage may not import io or pipeline: its copies of their sizes are held here.
    assert CHUNK_HAIRS == hair_prim.CHUNK_HAIRS
    assert BLOCKS_AT_ONCE >= parallel.GROW_THREADS


@pytest.mark.parametrize("laid", [0.0, 1.0])
def test_a_chunked_coat_costs_plan_and_layer_per_hair_plus_one_chunk(laid):
    types = resolve_types("mouse")
    shares = np.full(len(types), laid)
    one, ten, hundred = (estimate_memory(n, types, shares) for n in (CHUNK_HAIRS, 10 * CHUNK_HAIRS,
                                                                     100 * CHUNK_HAIRS))
    # The chunk's and the blocks' temporaries do not grow past one chunk ...
    assert ((one.chunk, one.blocks, one.clearance) == (ten.chunk, ten.blocks, ten.clearance)
            == (hundred.chunk, hundred.blocks, hundred.clearance))
    assert one.chunk == pytest.approx(CHUNK_HAIRS * chunk_bytes(one.points_per_hair), rel=1e-6)
    assert (one.clearance > 0) == (laid > 0)                # only streamlines query the skin
    # ... so each hair past the first chunk costs only its plan and layer bytes.
    per_hair = bytes_per_hair(types, shares)
    assert ten.per_hair == per_hair
    extra = (hundred.total - ten.total) / (90 * CHUNK_HAIRS)
    assert extra == pytest.approx(per_hair, abs=0.5)      # per_hair is rounded to a byte
    # Bounded by plan + layer + one chunk (+ the runtime and the growing blocks), well under the
    # whole coat's temporaries.
    bound = (budget.RUNTIME_BYTES + ten.hairs * (per_hair + 0.5)
             + CHUNK_HAIRS * chunk_bytes(ten.points_per_hair)
             + BLOCKS_AT_ONCE * budget.GROW_BLOCK * ten.points_per_hair * budget.BLOCK_BYTES_PER_SEGMENT
             + BLOCKS_AT_ONCE * clearance.PAIRS_PER_BLOCK * budget.PAIR_BYTES)
    assert ten.total <= bound
    assert ten.total < 0.7 * ten.hairs * (per_hair + chunk_bytes(ten.points_per_hair))


def test_a_coat_below_one_chunk_holds_all_its_hairs_as_a_chunk():
    types = resolve_types("mouse")
    small = estimate_memory(1000, types)
    assert small.chunk == pytest.approx(1000 * chunk_bytes(small.points_per_hair), abs=1)  # to the byte
    assert small.total >= budget.RUNTIME_BYTES


def test_ten_million_long_haired_mouse_hairs_fit_the_default_budget_and_a_billion_do_not():
    from usd_hairfield.groom import CoatRequest
    from usd_hairfield.errors import BudgetError

    types = resolve_types("mouse")
    laid = np.ones(len(types))
    budget.check_budget(10_000_000, CoatRequest(length_scale=5.0), types, laid)
    with pytest.raises(BudgetError, match="bytes per hair"):
        budget.check_budget(100_000_000, CoatRequest(length_scale=5.0), types, laid)


#: Runs its arguments as a child and prints the child's peak RSS: a launcher of its own, small when it
#: forks, because a child forked straight from this test process counts the test process's pages in
#: its peak (the peak survives exec).
_LAUNCHER = ("import resource, subprocess, sys\n"
             "run = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)\n"
             "sys.stderr.write(run.stderr.decode())\n"
             "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
             "sys.exit(run.returncode)\n")


def _peak_rss_of(command: list[str]) -> int:
    """Peak resident bytes of a process running ``command``."""
    run = subprocess.run([sys.executable, "-c", _LAUNCHER, *command], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return int(run.stdout.split()[-1]) * 1024  # KiB on Linux


@pytest.mark.skipif(sys.platform != "linux", reason="ru_maxrss is in KiB on Linux only")
@pytest.mark.parametrize("count, length_scale", [(150_000, 1.0), (40_000, 5.0)])
def test_a_measured_process_stays_under_its_estimate(tmp_path, count, length_scale):
    from pxr import Usd

    from usd_hairfield.groom.coat import streamline_shares
    from usd_hairfield.groom.request import coat_request
    from usd_hairfield.mesh.read import find_groomed_meshes, read_mesh_input
    from usd_hairfield.validation.checks import painted_density_scale

    text = MOUSE.read_text()
    assert COUNT_LINE in text
    lines = f"        uniform int hairfield:count = {count}\n"
    if length_scale != 1.0:
        lines += f"        float hairfield:lengthScale = {length_scale:g}\n"
    source = tmp_path / "mouse.usda"
    source.write_text(text.replace(COUNT_LINE, lines))

    stage = Usd.Stage.Open(str(source))
    mesh_input = read_mesh_input(find_groomed_meshes(stage)[0])
    request = coat_request(mesh_input, method="field", max_hairs=None,
                           density_scale=painted_density_scale(mesh_input))
    assert (request.count, request.length_scale) == (count, length_scale)
    types = resolve_types(request.preset, request.hair_types)
    estimate = estimate_memory(count, types, streamline_shares(mesh_input.mesh, request, types))

    peak = _peak_rss_of([sys.executable, "-m", "usd_hairfield.cli", "-q", "process", str(source),
                         "-o", str(tmp_path / "mouse.hair.usdc")])
    assert peak <= estimate.total, (peak, estimate)
    # Small coats: the fixed terms dominate (150,000 short hairs: 576 MB for a peak of 218 MiB since
    # the root blocks go straight into the plan's arrays, 231–241 MiB before).
    assert estimate.total <= 2.75 * peak, (peak, estimate)
