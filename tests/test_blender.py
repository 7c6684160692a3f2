"""Blender's USD importer (render purpose on, proxy and guide off by default) imports the full coat
once, never the viewport proxy (SPEC §13). Needs Blender's ``bpy``: the Python named by the
environment variable ``USD_HAIRFIELD_BPY_PYTHON``, or this one when it can import ``bpy``; skipped
otherwise. The import runs in a child process (Blender brings its own USD)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from pxr import Usd

import usd_hairfield
from usd_hairfield import authoring
from usd_scenes import sphere_asset

SCRIPT = Path(__file__).resolve().parent / "blender_import.py"


def _bpy_python() -> str | None:
    named = os.environ.get("USD_HAIRFIELD_BPY_PYTHON")
    if named:
        return named
    return sys.executable if importlib.util.find_spec("bpy") else None


def test_blender_imports_the_full_coat_once_and_not_the_proxy(tmp_path):
    python = _bpy_python()
    if python is None:
        pytest.skip("no Python with Blender's bpy (set USD_HAIRFIELD_BPY_PYTHON)")
    path = sphere_asset(tmp_path / "ball.usda", count=3000)
    stage = Usd.Stage.Open(str(path))
    authoring.apply_hair_field(stage.GetPrimAtPath("/World/Ball"), proxy_hairs=300)
    stage.GetRootLayer().Save()
    groomed = usd_hairfield.process(path).groomed_layer
    run = subprocess.run([python, str(SCRIPT), str(groomed)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    line = [text for text in run.stdout.splitlines() if text.startswith("CURVES ")]
    assert line, run.stdout + run.stderr
    curves = json.loads(line[-1].removeprefix("CURVES "))
    assert curves == {"curves": 3000}, curves      # the coat, once; no curves_proxy, no field guides
