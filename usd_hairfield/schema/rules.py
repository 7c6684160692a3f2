"""One rule per authored value: its attribute, type, range, unit and the words of its message.

Authoring checks a value before it writes it, the mesh reader and the groom stage before they use it,
and the validators report what breaks a rule: all of them through :meth:`Rule.check` and the tables
here, so that what one accepts the others accept, and a refusal reads the same wherever it happens.

The limits are the ones processing needs (the reasons are beside the rules). Pure Python: the
numpy-only stages and the ``pxr`` side import this alike.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

from ..errors import ConstraintError, HairFieldError
from . import tokens

INT32_MAX = 2**31 - 1
#: The most bends a hair may have: every bend adds a piece of at least one segment, and the memory
#: budget (``groom.budget``) counts curve points per hair, so the count is kept bounded.
MAX_BENDS = 12
#: The sharpest bend, degrees: a turn near 180° folds a piece back onto the one before it.
MAX_BEND_ANGLE = 150.0
MAX_MAP_RESOLUTION = 32768

_KINDS = ("int", "float", "bool", "token", "color", "names")


@dataclass(frozen=True)
class Rule:
    """The rule of one value.

    Attributes
    ----------
    name : the attribute (for a hair type its field: messages name ``hairtype:<type>:<field>``).
    key : the value's one Python name (keyword of the authoring API, dataclass attribute).
    kind : ``int``, ``float``, ``bool``, ``token``, ``color`` (three numbers) or ``names`` (strings).
    low, high : the range, inclusive unless ``low_open``; None = unbounded.
    unit : of the value as messages state it (``degrees``, ``mm``, ...); "" = dimensionless.
    allowed : the tokens a ``token`` may be.
    """

    name: str
    key: str
    kind: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    unit: str = ""
    allowed: tuple[str, ...] = ()

    def __post_init__(self):
        assert self.kind in _KINDS, self.kind

    @property
    def expect(self) -> str:
        """What a value must be, as every message of this rule says it."""
        if self.kind == "bool":
            return "True or False"
        if self.kind == "token":
            return "one of " + ", ".join(self.allowed)
        if self.kind == "color":
            return "three finite numbers (r, g, b)"
        if self.kind == "names":
            return "region names (a string or a list of strings)"
        noun = "an integer" if self.kind == "int" else "an angle" if self.unit == "degrees" else "a number"
        unit = f" {self.unit}" if self.unit else ""
        low, high = _shown(self.low), _shown(self.high)
        if self.high is None:
            return f"{noun} {'>' if self.low_open else '>='} {low}{unit}"
        if self.low_open:
            return f"{noun} in ({low}, {high}]{unit}"
        return f"{noun} in {low}..{high}{unit}"

    def convert(self, value):
        """The value as this rule's Python type; raises TypeError or ValueError when it is none."""
        if self.kind == "int":
            if _is_bool(value):
                raise TypeError(value)
            return operator.index(value)
        if self.kind == "float":
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(value)
            return value
        if self.kind == "bool":
            if not _is_bool(value):
                raise TypeError(value)
            return bool(value)
        if self.kind == "token":
            if not isinstance(value, str):
                raise TypeError(value)
            return value
        if self.kind == "color":
            rgb = tuple(float(c) for c in value)
            if len(rgb) != 3 or not all(map(math.isfinite, rgb)):
                raise ValueError(value)
            return rgb
        names = (value,) if isinstance(value, str) else tuple(value)
        if not all(isinstance(n, str) for n in names):
            raise TypeError(value)
        return names

    def problem(self, value, name: str | None = None) -> str | None:
        """The one message for ``value`` breaking this rule, or None when it keeps it.

        ``name`` is the attribute to name (default ``self.name``; a hair type's full attribute).
        """
        try:
            converted = self.convert(value)
        except (TypeError, ValueError):
            converted = None
        if converted is not None and self._in_range(converted):
            return None
        shown = _shown(value)
        if converted is not None and self.kind in ("int", "float") and self.low == 0 and converted < 0:
            shown = f"negative ({shown})"
        return f"{name or self.name} is {shown}; it must be {self.expect}"

    def check(self, value, name: str | None = None, *, problems: list | None = None,
              error: type[HairFieldError] = ConstraintError, prim: str | None = None):
        """``value`` converted, when it keeps the rule; else the problem, raised or collected.

        Parameters
        ----------
        value : the value to check.
        name : the attribute to name in the message (default ``self.name``).
        problems : None: raise the problem; a list: append it as an error and return None (a
            reader's "collect every problem" mode).
        error : the exception class of the problem.
        prim : the prim path the problem is about, when known.

        Raises
        ------
        ConstraintError (or ``error``)
            The value breaks the rule and ``problems`` is None.
        """
        message = self.problem(value, name)
        if message is None:
            return self.convert(value)
        report(error(message, prim=prim), problems)
        return None

    def _in_range(self, value) -> bool:
        if self.kind == "token":
            return value in self.allowed
        if self.kind not in ("int", "float"):
            return True
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or value <= self.high


def report(error: HairFieldError, problems: list | None) -> None:
    """Raise ``error``, or append it to ``problems`` (a reader collecting every problem)."""
    if problems is None:
        raise error
    problems.append(error)


def _is_bool(value) -> bool:
    return isinstance(value, bool) or type(value).__name__ == "bool_"   # numpy's bool too


def _shown(value) -> str:
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(value) if isinstance(value, str) else str(value)


def _non_negative(name, key, unit=""):
    return Rule(name, key, "float", low=0.0, unit=unit)


def _positive(name, key, unit=""):
    return Rule(name, key, "float", low=0.0, low_open=True, unit=unit)


# HairFieldAPI on the Mesh: keyword of ``apply_hair_field`` / ``HairFieldParams`` field → rule -------

FIELD_SETTINGS = {rule.key: rule for rule in (
    Rule(tokens.PRESET, "preset", "token", allowed=tokens.PRESET_TOKENS),
    Rule(tokens.COUNT, "count", "int", low=0, high=INT32_MAX),
    # numpy's SeedSequence, which the groom stage seeds from it, takes no negative seed.
    Rule(tokens.SEED, "seed", "int", low=0, high=INT32_MAX),
    _non_negative(tokens.EDGE_WEIGHT, "edge_weight"),
    _non_negative(tokens.COMB_WEIGHT, "comb_weight"),
    # 0° would lay the first segment flat on the skin (no hair stands), beyond 90° it leans backwards.
    Rule(tokens.LIFT_ANGLE, "lift_angle", "float", low=0.0, high=90.0, low_open=True, unit="degrees"),
    _positive(tokens.LENGTH_SCALE, "length_scale"),
    _non_negative(tokens.REGION_BLEND, "region_blend", "scene units"),
    # 0 = no pull, 1 = the free part of long hair hangs (SPEC §9); more would be more than hanging.
    Rule(tokens.GRAVITY, "gravity", "float", low=0.0, high=1.0),
    Rule(tokens.ROOT_PATTERN, "root_pattern", "token", allowed=tokens.ROOT_PATTERN_TOKENS),
    # 0 = no proxy; a proxy larger than the coat holds every hair.
    Rule(tokens.PROXY_HAIRS, "proxy_hairs", "int", low=0, high=INT32_MAX),
    Rule(tokens.BAKE_DIRECTION_MAP, "bake_direction_map", "bool"),
    Rule(tokens.DIRECTION_MAP_RESOLUTION, "direction_map_resolution", "int", low=1,
         high=MAX_MAP_RESOLUTION, unit="texels"),
)}

#: ``hairfield:density`` of a HairFieldRegionAPI subset.
REGION_DENSITY = _non_negative(tokens.REGION_DENSITY, "density", "hairs/mm²")

# HairTypeAPI:<name>: field of ``hairtype:<name>:<field>`` → rule (key: keyword of ``set_hair_type``)

HAIR_TYPE = {rule.name: rule for rule in (
    # A share: the types' fractions are normalised together, so any value >= 0 is usable.
    _non_negative(tokens.TYPE_FRACTION, "fraction"),
    _positive(tokens.TYPE_LENGTH_MEAN, "length_mean", "mm"),
    _non_negative(tokens.TYPE_LENGTH_STD_DEV, "length_std_dev", "mm"),
    _positive(tokens.TYPE_DIAMETER_MEAN, "diameter_mean", "µm"),
    _non_negative(tokens.TYPE_DIAMETER_STD_DEV, "diameter_std_dev", "µm"),
    Rule(tokens.TYPE_BENDS, "bends", "int", low=0, high=MAX_BENDS),
    Rule(tokens.TYPE_BENDS_MAX, "bends_max", "int", low=0, high=MAX_BENDS),
    Rule(tokens.TYPE_BEND_ANGLE, "bend_angle", "float", low=0.0, high=MAX_BEND_ANGLE, unit="degrees"),
    # tip diameter / root diameter: 1 = no taper, 0 = a sharp tip.
    Rule(tokens.TYPE_TIP_TAPER, "tip_taper", "float", low=0.0, high=1.0),
    _non_negative(tokens.TYPE_DROOP, "droop", "degrees"),
    Rule(tokens.HAIR_TYPE_COLOR, "color", "color"),
    Rule(tokens.TYPE_REGIONS, "regions", "names"),
)}
assert set(HAIR_TYPE) == {*tokens.HAIR_TYPE_FIELDS, tokens.HAIR_TYPE_COLOR}


# Constraint and groom primvars ------------------------------------------------------------------

@dataclass(frozen=True)
class PrimvarRule:
    """The rule of one constraint or groom primvar (SPEC §2.1).

    Attributes
    ----------
    name : the primvar's attribute name.
    interpolations : those allowed; the first is the domain the reader brings the values to (points,
        faces or face-vertices).
    negative : None if any finite value is allowed, else the plural noun of its values
        (``densities``, ``weights``), which must not be negative.
    """

    name: str
    interpolations: tuple[str, ...]
    negative: str | None = None

    def interpolation_problem(self, interpolation: str) -> str | None:
        if interpolation in self.interpolations:
            return None
        return (f"{self.name} has interpolation {interpolation!r}; use "
                + " or ".join(repr(a) for a in self.interpolations))

    def size_problem(self, n_values: int, interpolation: str, needs: int | None) -> str | None:
        if needs is None or n_values == needs:
            return None
        return f"{self.name} has {n_values} values but {interpolation} interpolation needs {needs}"

    def flatten_problem(self) -> str:
        return f"{self.name} cannot be flattened (its indices refer to missing values)"

    def non_finite_problem(self, count: int, first: int) -> str:
        return f"{self.name} has {count} non-finite (NaN or inf) values, first at element {first}"

    def negative_problem(self, count: int, minimum: float) -> str:
        return f"{self.name} has {count} negative {self.negative} (min {minimum:g})"

    def value_problems(self, values) -> list[str]:
        """The problems of a primvar's flattened values (a float array): non-finite values, and
        negative ones where the rule forbids them."""
        import numpy as np

        values = np.asarray(values, dtype=np.float64)
        found = []
        bad = ~np.isfinite(values)
        if bad.any():
            found.append(self.non_finite_problem(int(bad.sum()), int(np.argmax(bad))))
        negative = values < 0
        if self.negative and negative.any():
            found.append(self.negative_problem(int(negative.sum()), float(values[negative].min())))
        return found


PRIMVARS = {rule.name: rule for rule in (
    PrimvarRule(tokens.VERTEX_CONSTRAINT, ("vertex", "varying", "constant")),
    PrimvarRule(tokens.FACE_CONSTRAINT, ("uniform", "constant")),
    PrimvarRule(tokens.EDGE_CONSTRAINT, ("faceVarying", "constant")),
    PrimvarRule(tokens.EDGE_WEIGHT_PRIMVAR, ("faceVarying", "constant"), negative="weights"),
    PrimvarRule(tokens.DENSITY_PRIMVAR, ("constant", "uniform", "vertex", "varying", "faceVarying"),
                negative="densities"),
)}
