"""One rule per value (issue 11): whatever authoring accepts validates clean and processes; whatever it
refuses, validation reports and processing refuses, in the same words (the rule's message).

Driven by the tables of ``schema.rules``, so a rule added there is tested here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Sdf, UsdGeom, Vt

import usd_hairfield
from meshes import icosphere_arrays
from usd_hairfield import authoring
from usd_hairfield.errors import HairFieldError, InputError
from usd_hairfield.schema import rules, tokens
from usd_hairfield.validation import validate
from usd_scenes import define_mesh, new_stage

MESH = "/World/Ball"
TYPE = "zigzag"          # a type of the mouse preset: any one field of it may be overridden alone


def _asset(path):
    """A 1 mm icosphere (42 points) with a source and a sink, 40 hairs: quick to process."""
    points, faces = icosphere_arrays(1, 1.0)
    stage = new_stage(path, meters_per_unit=0.001)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    prim = define_mesh(stage, MESH, points, np.full(len(faces), 3), faces.ravel())
    authoring.apply_hair_field(prim, count=40, seed=2)
    authoring.set_vertex_constraints(prim, {0: -1.0, int(np.argmin(points @ points[0])): 1.0})
    authoring.add_region(prim, "back", range(10), 60.0)
    return stage, prim


#: Good values no bigger than these: a larger count is a real coat, which the budget check may refuse.
GOOD_HIGH = {tokens.COUNT: 100}


def _numbers(rule, good: bool) -> list:
    low, high = rule.low, rule.high
    if good:
        high = GOOD_HIGH.get(rule.name, high)
        values = [low + (1 if high is None else (high - low) / 2)] if rule.low_open else [low]
        values += [] if high is None else [high]
        return [int(v) for v in values] if rule.kind == "int" else values
    values = [low if rule.low_open else low - 1] + ([] if high is None else [high + 1])
    return values if rule.kind == "int" else values + [math.inf]


def _values(rule, good: bool) -> list:
    if rule.kind in ("int", "float"):
        return _numbers(rule, good)
    return {"bool": ([True, False], ["yes"]), "token": (list(rule.allowed), ["poodle"]),
            "color": ([(0.1, 0.2, 0.3)], [(1.0, 2.0)]),
            "names": (["back", ["Back", "legs"]], [[1, 2]])}[rule.kind][0 if good else 1]


# (rule, how authoring sets a value, the attribute its messages name)
def _field_case(rule):
    return rule, lambda prim, v: authoring.apply_hair_field(prim, **{rule.key: v}), rule.name


def _type_case(rule):
    attr = tokens.hair_type_attr(TYPE, rule.name)
    return rule, lambda prim, v: authoring.set_hair_type(prim, TYPE, **{rule.key: v}), attr


def _region_case(rule):
    return rule, lambda prim, v: authoring.add_region(prim, "back", range(10), v), rule.name


CASES = ([_field_case(r) for r in rules.FIELD_SETTINGS.values()]
         + [_type_case(r) for r in rules.HAIR_TYPE.values()] + [_region_case(rules.REGION_DENSITY)])
GOOD = [(rule, author, attr, v) for rule, author, attr in CASES for v in _values(rule, True)]
BAD = [(rule, author, attr, v) for rule, author, attr in CASES for v in _values(rule, False)]
# The two disagreements issue 11 found, explicitly: authoring let these through, processing refused.
BAD += [(rules.HAIR_TYPE[tokens.TYPE_BENDS], *_type_case(rules.HAIR_TYPE[tokens.TYPE_BENDS])[1:], 20),
        (rules.HAIR_TYPE[tokens.TYPE_BEND_ANGLE], *_type_case(rules.HAIR_TYPE[tokens.TYPE_BEND_ANGLE])[1:], 160)]


def _id(case):
    return f"{case[2]}={case[3]!r}"


def _errors(stage):
    return [p for p in validate(stage, include_usd=False) if p.is_error]


def _raw_set(stage, attr_name, rule, value) -> bool:
    """Author ``value`` on the attribute past authoring's checks; False when USD cannot hold it."""
    prim = stage.GetPrimAtPath(MESH + "/back" if rule is rules.REGION_DENSITY else MESH)
    if rule in rules.HAIR_TYPE.values():
        prim.ApplyAPI(tokens.HAIR_TYPE_API, TYPE)
    attr = prim.GetAttribute(attr_name)
    try:
        if not attr.Set(value):
            return False
    except Exception:   # Boost.Python ArgumentError: not of the attribute's type
        return False
    got = attr.Get()
    return got == value or (isinstance(got, float) and np.float32(value) == got)


@pytest.mark.parametrize("rule, author, attr, value", GOOD, ids=[_id(c) for c in GOOD])
def test_what_authoring_accepts_validates_clean_and_processes(tmp_path, rule, author, attr, value):
    stage, prim = _asset(tmp_path / "a.usda")
    author(prim, value)
    stage.GetRootLayer().Save()
    assert _errors(stage) == []
    result = usd_hairfield.process(tmp_path / "a.usda")
    assert result.meshes


@pytest.mark.parametrize("rule, author, attr, value", BAD, ids=[_id(c) for c in BAD])
def test_what_authoring_refuses_validation_reports_and_processing_refuses_in_the_same_words(
        tmp_path, rule, author, attr, value):
    message = rule.problem(value, attr)
    assert message, "a refused value breaks its rule"
    stage, prim = _asset(tmp_path / "a.usda")
    with pytest.raises(InputError) as refused:
        author(prim, value)
    assert refused.value.problem == message
    if not _raw_set(stage, attr, rule, value):
        return  # USD's type cannot hold it: no file can carry the value
    stage.GetRootLayer().Save()
    assert message in [p.message for p in _errors(stage)]
    with pytest.raises(HairFieldError) as processing:
        usd_hairfield.process(tmp_path / "a.usda")
    assert processing.value.problem == message


def test_a_fraction_above_one_is_accepted_everywhere_with_a_warning(tmp_path):
    stage, prim = _asset(tmp_path / "a.usda")
    authoring.set_hair_type(prim, "guard", fraction=1.5)
    stage.GetRootLayer().Save()
    problems = validate(stage, include_usd=False)
    assert [(p.severity, p.validator) for p in problems] == [("warning", "usdHairField:HairTypes")]
    assert usd_hairfield.process(tmp_path / "a.usda").meshes


# Constraint and density primvars ---------------------------------------------------------------------

def _primvar(prim, name, values, interpolation):
    primvar = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(tokens.primvar_base(name),
                                                      Sdf.ValueTypeNames.FloatArray, interpolation)
    primvar.SetInterpolation(interpolation)
    primvar.Set(Vt.FloatArray([float(v) for v in values]))


def _primvar_cases():
    sizes = {"constant": 1, "uniform": 80, "vertex": 42, "varying": 42, "faceVarying": 240}
    for rule in rules.PRIMVARS.values():
        domain = rule.interpolations[0]
        n = sizes[domain]
        wrong = [i for i in ("uniform", "faceVarying") if i not in rule.interpolations]
        if wrong:
            yield rule, [0.0] * sizes[wrong[0]], wrong[0], rule.interpolation_problem(wrong[0])
        yield rule, [0.0] * (n + 1), domain, rule.size_problem(n + 1, domain, n)
        yield rule, [math.nan] + [0.0] * (n - 1), domain, rule.non_finite_problem(1, 0)
        if rule.negative:
            yield rule, [-2.0] + [0.0] * (n - 1), domain, rule.negative_problem(1, -2.0)


PRIMVAR_CASES = list(_primvar_cases())


@pytest.mark.parametrize("rule, values, interpolation, message", PRIMVAR_CASES,
                         ids=[f"{c[0].name.split(':')[-1]}-{c[3].split(' has ')[1][:20]}" for c in PRIMVAR_CASES])
def test_a_bad_primvar_is_reported_and_refused_in_the_same_words(tmp_path, rule, values, interpolation,
                                                                  message):
    stage, prim = _asset(tmp_path / "a.usda")
    _primvar(prim, rule.name, values, interpolation)
    stage.GetRootLayer().Save()
    assert message in [p.message for p in _errors(stage)]
    with pytest.raises(HairFieldError) as processing:
        usd_hairfield.process(tmp_path / "a.usda")
    assert processing.value.problem == message


@pytest.mark.parametrize("author, message", [
    (lambda prim: authoring.set_vertex_constraints(prim, {0: math.nan}),
     rules.PRIMVARS[tokens.VERTEX_CONSTRAINT].non_finite_problem(1, 0)),
    (lambda prim: authoring.set_face_constraints(prim, np.ones(81)),
     rules.PRIMVARS[tokens.FACE_CONSTRAINT].size_problem(81, "uniform", 80)),
    (lambda prim: authoring.apply_hair_field(prim, density=-2.0),
     rules.PRIMVARS[tokens.DENSITY_PRIMVAR].negative_problem(1, -2.0)),
])
def test_authoring_refuses_primvars_in_the_rules_words(tmp_path, author, message):
    _, prim = _asset(tmp_path / "a.usda")
    with pytest.raises(InputError) as refused:
        author(prim)
    assert refused.value.problem == message


def test_every_rule_names_a_token_and_states_its_range():
    for rule in [*rules.FIELD_SETTINGS.values(), *rules.HAIR_TYPE.values(), rules.REGION_DENSITY]:
        assert rule.expect and rule.problem(_values(rule, False)[0], "x").startswith("x is ")
    assert set(rules.HAIR_TYPE) == {*tokens.HAIR_TYPE_FIELDS, tokens.HAIR_TYPE_COLOR}
    assert rules.HAIR_TYPE[tokens.TYPE_BENDS].expect == "an integer in 0..12"
    assert rules.HAIR_TYPE[tokens.TYPE_BEND_ANGLE].expect == "an angle in 0..150 degrees"
