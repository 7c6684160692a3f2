"""The memory guard: huge coats are refused at once, with a one-line message."""

import tracemalloc
from dataclasses import replace

import numpy as np
import pytest

from meshes import grid_plane, icosphere
from usd_hairfield.errors import BudgetError, InputError
from usd_hairfield.groom import CoatRequest, bytes_per_hair, estimate_hairs, plan_coat, resolve_types
from usd_hairfield.groom.budget import estimate_memory
from test_groom_density import FlatField


def test_character_at_mouse_density_is_refused_before_any_hair_is_allocated():
    body = icosphere(6, radius=50.0)                       # 82k triangles, r = 50 cm: ~3e5 mm²·…
    request = CoatRequest(mm_per_unit=10.0)
    tracemalloc.start()  # numpy reports its buffers to tracemalloc
    try:
        with pytest.raises(BudgetError) as caught:
            plan_coat(body, FlatField(), request)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    n = estimate_hairs(body, request)
    # "At once" means from the mesh alone: not even one byte per hair was allocated before refusing
    # (the plan alone would need up to 36 bytes per hair; the mesh's own arrays are about 3 MB).
    assert peak < n
    assert n == pytest.approx(63.2 * 4 * np.pi * 500.0 ** 2, rel=0.01)
    message = str(caught.value)
    assert "\n" not in message
    assert f"{n:,} hairs" in message and "GiB" in message
    assert "hairfield:count" in message and "primvars:hairfield:density" in message


def test_max_hairs_caps_and_the_budget_limits():
    mesh = grid_plane(4, 4, 10.0)                         # 100 mm² → 6,320 hairs
    capped = plan_coat(mesh, FlatField(), CoatRequest(mm_per_unit=1.0, max_hairs=1000))
    assert (capped.n_hairs, capped.asked_hairs) == (1000, 6320)
    per_hair = bytes_per_hair(resolve_types("mouse"))     # plan 40 + layer 16·P + 64, P ≈ 5.4
    assert 150 <= per_hair <= 250
    need = estimate_memory(6320, resolve_types("mouse")).total
    with pytest.raises(BudgetError, match="memory budget"):
        plan_coat(mesh, FlatField(), CoatRequest(mm_per_unit=1.0, memory_budget=need - 1))
    plan = plan_coat(mesh, FlatField(), CoatRequest(mm_per_unit=1.0, memory_budget=need))
    assert plan.n_hairs == 6320
    assert estimate_hairs(mesh, CoatRequest(count=12)) == 12


@pytest.mark.parametrize("request_, message", [
    (CoatRequest(count=-1), "hairfield:count is negative"),
    (CoatRequest(lift_angle=0.0), "liftAngle"),
    (CoatRequest(method="gale"), "unknown method"),
    (CoatRequest(mm_per_unit=0.0), "metersPerUnit"),
])
def test_bad_requests_are_input_errors(request_, message):
    with pytest.raises(InputError, match=message):
        plan_coat(grid_plane(2, 2), FlatField(), request_)


def test_field_method_needs_a_field():
    with pytest.raises(InputError, match="needs a solved tangent field"):
        plan_coat(grid_plane(2, 2), None, CoatRequest())


def test_long_coats_count_their_streamline_points():
    mesh = icosphere(3, radius=40.0)      # r = 4 cm: guard hair 5× the mouse's is a streamline
    types = resolve_types("mouse")
    short, laid = bytes_per_hair(types), bytes_per_hair(types, np.ones(len(types)))
    assert laid > 1.5 * short                             # 10+ segments a streamline, about 5 drawn
    hairs = 5000
    budget = estimate_memory(hairs, types).total          # fits just, as drawn
    request = CoatRequest(mm_per_unit=1.0, count=hairs, memory_budget=budget)
    assert plan_coat(mesh, FlatField(), request).n_hairs == hairs             # short hair: drawn
    for long_coat in (dict(length_scale=5.0), dict(gravity=1.0, down=(0.0, 0.0, -1.0))):
        with pytest.raises(BudgetError, match="bytes per hair"):
            plan_coat(mesh, FlatField(), replace(request, **long_coat))
