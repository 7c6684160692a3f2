"""The codeless schema plugin: registration, definitions, consistency of its files, and the three ways
USD finds it (importing the package, PXR_PLUGINPATH_NAME at the repository root, an installed wheel)."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from pxr import Plug, Sdf, Usd, UsdGeom

from usd_hairfield.schema import tokens
from usd_hairfield.schema.plugin import plugin_path, register_plugin

ROOT = Path(__file__).resolve().parent.parent
SCHEMAS = ROOT / "schemas"

# What a process that never imports the package prints when USD knows the schemas.
PROBE = (
    "from pxr import Usd, UsdGeom\n"
    "d = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition('HairFieldAPI')\n"
    "s = Usd.Stage.CreateInMemory()\n"
    "m = UsdGeom.Mesh.Define(s, '/m').GetPrim()\n"
    "x = s.DefinePrim('/x', 'Xform')\n"
    "print(d.GetAttributeFallbackValue('hairfield:directionMapResolution'),\n"
    "      bool(m.CanApplyAPI('HairFieldAPI')), bool(x.CanApplyAPI('HairFieldAPI')),\n"
    "      Usd.SchemaRegistry.IsMultipleApplyAPISchema('HairTypeAPI')) if d else print('unknown')\n"
)
PROBE_KNOWN = "1024 True False True"


def _probe(plugin_dir: Path, cwd: Path) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PXR_PLUGINPATH_NAME")}
    env["PXR_PLUGINPATH_NAME"] = str(plugin_dir)
    done = subprocess.run([sys.executable, "-c", PROBE], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


@pytest.fixture(scope="module")
def registry():
    register_plugin()
    return Usd.SchemaRegistry()


@pytest.fixture
def stage():
    return Usd.Stage.CreateInMemory()


# Registration and definitions -----------------------------------------------------------------------

def test_registry_knows_the_three_types(registry):
    # Idempotent: a second call finds the same plugin and registers nothing new.
    assert register_plugin().name == register_plugin().name == tokens.PLUGIN_NAME
    assert Path(Plug.Registry().GetPluginWithName(tokens.PLUGIN_NAME).path) == plugin_path()
    layer = Sdf.Layer.OpenAsAnonymous(str(SCHEMAS / "generatedSchema.usda"))
    for alias, type_name, multiple in [(tokens.HAIR_FIELD_API, tokens.HAIR_FIELD_API_TYPE, False),
                                       (tokens.REGION_API, tokens.REGION_API_TYPE, False),
                                       (tokens.HAIR_TYPE_API, tokens.HAIR_TYPE_API_TYPE, True)]:
        generated = layer.GetPrimAtPath(f"/{alias}")
        assert set(registry.FindAppliedAPIPrimDefinition(alias).GetPropertyNames()) == \
            set(generated.properties.keys()), alias
        assert Usd.SchemaRegistry.GetSchemaTypeName(
            Usd.SchemaRegistry.GetTypeFromSchemaTypeName(alias)) == alias
        assert str(Usd.SchemaRegistry.GetTypeFromSchemaTypeName(alias).typeName) == type_name
        assert Usd.SchemaRegistry.IsMultipleApplyAPISchema(alias) is multiple
        assert Usd.SchemaRegistry.IsAppliedAPISchema(alias)


@pytest.mark.parametrize("name, type_name, fallback, interpolation", [
    (tokens.VERTEX_CONSTRAINT, "float[]", None, "vertex"),
    (tokens.EDGE_CONSTRAINT, "float[]", None, "faceVarying"),
    (tokens.EDGE_WEIGHT_PRIMVAR, "float[]", None, "faceVarying"),
    (tokens.FACE_CONSTRAINT, "float[]", None, "uniform"),
    (tokens.DENSITY_PRIMVAR, "float[]", None, "constant"),
    (tokens.PRESET, "token", "mouse", None),
    (tokens.COUNT, "int", 0, None),
    (tokens.SEED, "int", 0, None),
    (tokens.EDGE_WEIGHT, "float", 10.0, None),
    (tokens.COMB_WEIGHT, "float", 100.0, None),
    (tokens.LIFT_ANGLE, "float", 20.0, None),
    (tokens.LENGTH_SCALE, "float", 1.0, None),
    (tokens.REGION_BLEND, "float", 0.0, None),
    (tokens.ROOT_PATTERN, "token", "blueNoise", None),
    (tokens.BAKE_DIRECTION_MAP, "bool", False, None),
    (tokens.DIRECTION_MAP_RESOLUTION, "int", 1024, None),
    (tokens.DENSITY_MAP, "asset", None, None),
    (tokens.DIRECTION_MAP, "asset", None, None),
])
def test_hair_field_api_properties(registry, name, type_name, fallback, interpolation):
    definition = registry.FindAppliedAPIPrimDefinition(tokens.HAIR_FIELD_API)
    prop = definition.GetAttributeDefinition(name)
    assert prop, name
    assert str(prop.GetTypeName()) == type_name
    assert prop.GetFallbackValue() == fallback
    assert prop.GetMetadata("interpolation") == interpolation
    assert prop.GetDocumentation()
    is_primvar = name.startswith("primvars:")
    assert prop.GetVariability() == (Sdf.VariabilityVarying if is_primvar or type_name == "asset"
                                     else Sdf.VariabilityUniform)


def test_hair_field_api_preset_tokens_and_output_relationship(registry):
    definition = registry.FindAppliedAPIPrimDefinition(tokens.HAIR_FIELD_API)
    assert tuple(definition.GetAttributeDefinition(tokens.PRESET).GetMetadata("allowedTokens")) == \
        tokens.PRESET_TOKENS
    assert definition.GetRelationshipDefinition(tokens.OUTPUT)
    assert definition.GetRelationshipDefinition(tokens.COMBS)
    assert len(definition.GetPropertyNames()) == 22


def test_region_and_hair_type_properties(registry, stage):
    region = registry.FindAppliedAPIPrimDefinition(tokens.REGION_API)
    assert list(region.GetPropertyNames()) == [tokens.REGION_DENSITY]
    assert str(region.GetAttributeDefinition(tokens.REGION_DENSITY).GetTypeName()) == "float"

    mesh = UsdGeom.Mesh.Define(stage, "/m").GetPrim()
    assert mesh.ApplyAPI(tokens.HAIR_TYPE_API, "guard")
    expected = {"fraction": "float", "lengthMean": "float", "lengthStdDev": "float",
                "diameterMean": "float", "diameterStdDev": "float", "bends": "int",
                "bendAngle": "float", "tipTaper": "float", tokens.HAIR_TYPE_COLOR: "color3f",
                "bendsMax": "int", "droop": "float", "regions": "string[]"}
    assert set(expected) == {*tokens.HAIR_TYPE_FIELDS, tokens.HAIR_TYPE_COLOR}
    for field, type_name in expected.items():
        attr = mesh.GetAttribute(tokens.hair_type_attr("guard", field))
        assert attr and str(attr.GetTypeName()) == type_name, field
        assert attr.GetVariability() == Sdf.VariabilityUniform
        assert attr.Get() is None  # no fallback: unauthored means "the preset's value"
    assert not mesh.GetAttribute(tokens.hair_type_attr("awl", "fraction"))


def test_can_apply_only_to_the_right_prim_types(registry, stage):
    mesh = UsdGeom.Mesh.Define(stage, "/m").GetPrim()
    xform = stage.DefinePrim("/x", "Xform")
    sphere = stage.DefinePrim("/s", "Sphere")
    subset = UsdGeom.Subset.Define(stage, "/m/region").GetPrim()
    assert mesh.CanApplyAPI(tokens.HAIR_FIELD_API)
    assert mesh.CanApplyAPI(tokens.HAIR_TYPE_API, "guard")
    assert not mesh.CanApplyAPI(tokens.REGION_API)
    for prim in (xform, sphere, subset):
        assert not prim.CanApplyAPI(tokens.HAIR_FIELD_API), prim.GetTypeName()
        assert not prim.CanApplyAPI(tokens.HAIR_TYPE_API, "guard"), prim.GetTypeName()
    assert subset.CanApplyAPI(tokens.REGION_API)
    assert not xform.CanApplyAPI(tokens.REGION_API)


def test_register_after_the_schema_registry_exists_raises():
    # USD builds its schema registry once; registering later cannot work and must say so.
    code = ("import sys; sys.path.insert(0, sys.argv[1])\n"
            "from pxr import Usd; Usd.SchemaRegistry()\n"
            "try:\n"
            "    from usd_hairfield.schema.plugin import register_plugin\n"
            "    register_plugin()\n"
            "except Exception as e:\n"
            "    print(type(e).__name__, e)\n")
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    done = subprocess.run([sys.executable, "-c", code, str(ROOT)], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("HairFieldError") and "PXR_PLUGINPATH_NAME" in done.stdout


# The files of the plugin ---------------------------------------------------------------------------

def _describe(layer: Sdf.Layer, *, source: bool) -> dict:
    """{class: {generated property name: (type, variability, default, interpolation, allowedTokens)}}."""
    described = {}
    for prim in layer.rootPrims:
        if prim.specifier != Sdf.SpecifierClass:
            continue
        prefix = prim.customData.get("propertyNamespacePrefix") if source else None
        props = {}
        for prop in prim.properties:
            name = f"{prefix}:__INSTANCE_NAME__:{prop.name}" if prefix else prop.name
            if isinstance(prop, Sdf.AttributeSpec):
                props[name] = (str(prop.typeName), prop.variability, prop.default,
                               prop.GetInfo("interpolation") if prop.HasInfo("interpolation") else None,
                               tuple(prop.allowedTokens) if prop.HasInfo("allowedTokens") else None,
                               bool(prop.documentation))
            else:
                props[name] = ("rel", prop.variability, None, None, None, bool(prop.documentation))
        described[prim.name] = props
    return described


def test_schema_and_generated_schema_describe_the_same_classes():
    source = _describe(Sdf.Layer.OpenAsAnonymous(str(SCHEMAS / "schema.usda")), source=True)
    generated = _describe(Sdf.Layer.OpenAsAnonymous(str(SCHEMAS / "generatedSchema.usda")), source=False)
    assert list(source) == [tokens.HAIR_FIELD_API, tokens.REGION_API, tokens.HAIR_TYPE_API]
    assert source == generated
    assert all(doc for props in source.values() for *_, doc in props.values())


def test_generator_reproduces_the_committed_files():
    spec = importlib.util.spec_from_file_location("schema_generate", SCHEMAS / "generate.py")
    generate = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(generate)
    for path, text in generate.outputs().items():
        assert path.read_bytes() == text.encode("utf-8"), f"{path.name} is stale: run schemas/generate.py"


def test_pluginfo_is_a_codeless_resource_plugin():
    import json

    plugin, = json.loads((ROOT / "plugInfo.json").read_text())["Plugins"]
    assert (plugin["Type"], plugin["Root"], plugin["ResourcePath"]) == ("resource", ".", "schemas")
    assert "LibraryPath" not in plugin and plugin["Name"] == tokens.PLUGIN_NAME
    types = plugin["Info"]["Types"]
    assert types[tokens.HAIR_FIELD_API_TYPE]["apiSchemaCanOnlyApplyTo"] == ["Mesh"]
    assert types[tokens.REGION_API_TYPE]["apiSchemaCanOnlyApplyTo"] == ["GeomSubset"]
    assert types[tokens.HAIR_TYPE_API_TYPE]["schemaKind"] == "multipleApplyAPI"


# Found without importing the package --------------------------------------------------------------

def test_plugin_path_is_the_repository_root_in_a_checkout():
    assert plugin_path() == ROOT


def test_found_through_pxr_pluginpath_name_at_the_repository_root(tmp_path):
    assert _probe(ROOT, tmp_path) == PROBE_KNOWN


def test_unknown_without_the_plugin_path(tmp_path):
    # The probe can fail: without the plugin USD knows none of it.
    assert _probe(tmp_path, tmp_path) == "unknown"


_HAVE_BUILD = importlib.util.find_spec("build") is not None and importlib.util.find_spec("hatchling") is not None


@pytest.mark.skipif(not _HAVE_BUILD, reason="needs the test extra (build, hatchling)")
def test_found_from_an_installed_wheel(tmp_path):
    # Build from a copy so the checkout gets no build/ or dist/ litter.
    source = tmp_path / "src"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(
        ".git", "__pycache__", "*.pyc", "build", "dist", ".pytest_cache", "tests", "examples"))
    subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir",
                    str(tmp_path / "dist"), str(source)], check=True, capture_output=True, timeout=120)
    wheel, = (tmp_path / "dist").glob("usd_hairfield-*.whl")

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(venv)],
                   check=True, capture_output=True, timeout=60)
    python = venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    purelib = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                  check=True, capture_output=True, text=True).stdout.strip())
    # The test interpreter may itself be a venv: let the new one see its usd-core and numpy too.
    outer = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (purelib / "outer_env.pth").write_text("\n".join(sorted(outer)) + "\n")
    # --ignore-installed: the outer environment may hold an install of the package itself (CI
    # installs it), which pip would otherwise take as already satisfied.
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
                    "--ignore-installed", "--no-index", "--disable-pip-version-check", "--quiet",
                    str(wheel)],
                   check=True, capture_output=True, timeout=120)

    outside = tmp_path / "elsewhere"
    outside.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PXR_PLUGINPATH_NAME")}
    printed = subprocess.run([str(python), "-c", "import usd_hairfield.schema.plugin as p; print(p.plugin_path())"],
                             cwd=outside, env=env, check=True, capture_output=True, text=True,
                             timeout=60).stdout.strip()
    installed = Path(printed)
    assert installed == purelib / "usd_hairfield" / "_plugin"
    assert (installed / "plugInfo.json").is_file()
    assert (installed / "schemas" / "generatedSchema.usda").read_bytes() == \
        (SCHEMAS / "generatedSchema.usda").read_bytes()
    assert _probe(installed, outside) == PROBE_KNOWN
