"""The publish-hook check: the package's validators in USD's ``UsdValidation`` registry, and ``validate()``.

Every validator is registered under the keyword ``hairfield`` and named ``usdHairField:<Check>``, so
any tool driving USD's validation framework (``UsdValidation.ValidationContext(keywords=["hairfield"])``)
runs them. :func:`validate` runs them together with USD's own validators and returns every problem it
finds, each with its prim path: it never stops at the first one.

Registering is cheap (``import usd_hairfield`` does it); the checks themselves live in
:mod:`.checks` and load, with the stages whose rules they apply, when a validator first runs.

Severity: an *error* is input the pipeline refuses or would have to guess about (a primvar of the
wrong size, a negative density, an unknown preset); a *warning* is input the pipeline handles with a
stated fallback (a mesh without constraints, an ``unrestricted`` region family, fractions above 1).
Every range and its message comes from ``schema.rules``, the table authoring and the stages use.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from pxr import Sdf, Usd, UsdValidation

from ..errors import HairFieldError
from ..io.layers import open_stage
from ..schema import rules, tokens

ERROR = "error"
WARNING = "warning"

#: Our checks: name (the validator is ``usdHairField:<name>``) → (runs only on Mesh prims with
#: HairFieldAPI, the rule as the registry documents it). The code is in :mod:`.checks`.
def _stated(table) -> str:
    """The rules of a table of ``schema.rules`` as the registry documents them."""
    return "; ".join(f"{rule.name.rsplit(':', 1)[-1]}: {rule.expect}" for rule in table.values()
                     if rule.kind in ("int", "float", "token"))


CHECKS = {
    "SchemaPlacement": (False,
        f"{tokens.HAIR_FIELD_API} and {tokens.HAIR_TYPE_API} apply to Mesh prims only, "
        f"{tokens.REGION_API} to GeomSubsets of family {tokens.REGION_FAMILY} under a Mesh with "
        f"{tokens.HAIR_FIELD_API}."),
    "MeshTopology": (True,
        "The groomed mesh has finite points and a usable topology (face counts and indices "
        "consistent, at least one face, no non-manifold edge)."),
    "ConstraintPrimvars": (True,
        "Constraint and density primvars have an allowed interpolation, as many values as it needs "
        "on this mesh (indexed primvars flattened), finite values, and no negative densities or "
        "weights."),
    "FieldSettings": (True,
        f"The {tokens.HAIR_FIELD_API} settings keep their rules ({_stated(rules.FIELD_SETTINGS)}), "
        f"metersPerUnit > 0, and a mesh baking a direction map has {tokens.ST}."),
    "Regions": (True,
        f"Region subsets (family {tokens.REGION_FAMILY}) are face subsets with face indices in range, "
        f"{tokens.REGION_DENSITY} {rules.REGION_DENSITY.expect} and {tokens.REGION_API}, in a "
        f"partition or nonOverlapping family (an unrestricted family, and its overlaps, and a region "
        f"without density are warnings)."),
    "HairTypes": (True,
        f"{tokens.HAIR_TYPE_API} instances keep the rules of their fields ({_stated(rules.HAIR_TYPE)}) "
        f"and have only known fields; a new type sets {tokens.TYPE_LENGTH_MEAN} and "
        f"{tokens.TYPE_DIAMETER_MEAN}; the fractions of the preset with its overrides sum to at most "
        f"1 (above: a warning, they are normalised)."),
    "Coverage": (True,
        "The mesh, and each of its connected components, carries at least one constraint; where "
        "none does, the field falls back to the stage's down direction along the surface (a "
        "warning)."),
    "Combs": (True,
        f"Every target of {tokens.COMBS} is a BasisCurves stroke or a prim holding them, each stroke "
        f"with at least two finite points; a stroke farther from the skin than a tenth of the mesh's "
        f"size is a warning (only its part near the skin combs)."),
    "Balance": (True,
        "On every closed piece of the mesh the sources and sinks balance, and so do the vortices; "
        "where they do not, the field spreads the excess over the whole piece (a warning)."),
    "HairBudget": (True,
        f"The number of hairs ({tokens.COUNT}, or density × area in mm² through the stage's "
        f"metersPerUnit) fits the groom stage's memory budget."),
}

#: USD validators ``validate()`` leaves out: rules for ``.usdz`` packages (an asset being published
#: is not one yet) and shader compliance, which needs the renderers' Sdr shader plugins.
USD_EXCLUDED_KEYWORDS = frozenset({"UsdzValidators"})
USD_EXCLUDED_VALIDATORS = frozenset({"usdShadeValidators:ShaderSdrCompliance"})

_PREFIX = tokens.PLUGIN_NAME + ":"

@dataclass(frozen=True)
class Problem:
    """One problem found in a file.

    Attributes
    ----------
    severity : ``"error"`` or ``"warning"``.
    prim : path of the prim it is about (``/`` for the stage itself).
    validator : name of the validator that found it (``usdHairField:ConstraintPrimvars``,
        ``usdGeomValidators:StageMetadataChecker``, ...).
    message : the problem, one line.
    """

    severity: str
    prim: str
    validator: str
    message: str

    @property
    def is_error(self) -> bool:
        return self.severity == ERROR

    def __str__(self) -> str:
        return f"{self.severity}: {self.prim}: {self.message} [{self.validator}]"


# Running the validators -----------------------------------------------------------------------------

def validate(stage_or_path, *, include_usd: bool = True) -> list[Problem]:
    """Every problem of a stage or file: ours (keyword ``hairfield``) and, optionally, USD's own.

    Parameters
    ----------
    stage_or_path : a ``Usd.Stage`` or the path of any USD file (never modified).
    include_usd : also run USD's core validators (stage metadata, composition, geom subsets,
        encapsulation, shading, skinning, ...) except those in :data:`USD_EXCLUDED_KEYWORDS` and
        :data:`USD_EXCLUDED_VALIDATORS`.

    Returns
    -------
    The problems, de-duplicated and sorted by prim path (errors before warnings on one prim).

    Raises
    ------
    InputError
        The file does not exist or is not a readable USD file (``io.layers.open_input``).
    """
    stage = stage_or_path if isinstance(stage_or_path, Usd.Stage) else open_stage(stage_or_path)
    register_validators()
    registry = UsdValidation.ValidationRegistry()
    metadata = list(registry.GetValidatorMetadataForKeyword(tokens.VALIDATOR_KEYWORD))
    if include_usd:
        metadata += [m for m in registry.GetAllValidatorMetadata()
                     if not m.isSuite and not str(m.name).startswith(_PREFIX)
                     and m.name not in USD_EXCLUDED_VALIDATORS
                     and not USD_EXCLUDED_KEYWORDS.intersection(m.GetKeywords())]
    validators = registry.GetOrLoadValidatorsByName([m.name for m in metadata])
    # Instance proxies too: the pipeline finds groomed meshes inside instances (and refuses them).
    errors = UsdValidation.ValidationContext(validators).Validate(
        stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
    return sorted({_problem(error) for error in errors},
                  key=lambda p: (p.prim, p.severity != ERROR, p.validator, p.message))


def _problem(error: UsdValidation.ValidationError) -> Problem:
    severity = ERROR if error.GetType() == UsdValidation.ValidationErrorType.Error else WARNING
    return Problem(severity, _site_prim(error), str(error.GetValidator().GetMetadata().name),
                   " ".join(error.GetMessage().split()))


def _site_prim(error: UsdValidation.ValidationError) -> str:
    for site in error.GetSites():
        if site.IsPrim():
            return str(site.GetPrim().GetPath())
        if site.IsProperty():
            return str(site.GetProperty().GetPrimPath())
    return "/"


# Registration ---------------------------------------------------------------------------------------

def validator_names() -> tuple[str, ...]:
    """Names of the package's validators, as the registry knows them."""
    return tuple(_PREFIX + check for check in CHECKS)


def register_validators() -> None:
    """Register the package's validators with USD's ``UsdValidation`` registry (keyword ``hairfield``).

    Safe to call any number of times: a validator already registered is left alone.
    """
    registry = UsdValidation.ValidationRegistry()
    for check, (groomed_only, doc) in CHECKS.items():
        name = _PREFIX + check
        if registry.HasValidator(name):
            continue
        # The schema type lets registry queries find them by HairFieldAPI; the task still filters
        # itself, so that a validator run directly on any prim is safe.
        schema_types = [tokens.HAIR_FIELD_API_TYPE] if groomed_only else []
        registry.RegisterPrimValidator(
            UsdValidation.ValidatorMetadata(name=name, doc=doc, keywords=[tokens.VALIDATOR_KEYWORD],
                                            schemaTypes=schema_types, isTimeDependent=False),
            _task(check, groomed_only))


def _task(check: str, groomed_only: bool):
    """The validator's task: runs ``checks.<check in snake case>`` and turns its findings into
    ValidationErrors. A HairFieldError a reader raises becomes one error instead of escaping into
    USD's validation loop."""
    function = re.sub(r"(?<!^)(?=[A-Z])", "_", check).lower()

    def task(prim: Usd.Prim, time_range=None):
        from . import checks

        # The pipeline refuses groomed meshes in instances (SchemaPlacement says so): nothing more to check.
        if prim.IsPseudoRoot() or (groomed_only and (not checks.is_groomed(prim) or prim.IsInstanceProxy())):
            return []
        try:
            found = getattr(checks, function)(prim)
        except HairFieldError as exc:
            found = [(ERROR, exc.problem)]
        return [_usd_error(prim, check, *problem) for problem in found]

    return task


def _usd_error(prim: Usd.Prim, check: str, severity: str, message: str,
               path: Sdf.Path | None = None) -> UsdValidation.ValidationError:
    types = UsdValidation.ValidationErrorType
    kind = types.Error if severity == ERROR else types.Warn
    site = UsdValidation.ValidationErrorSite(prim.GetStage(), path or prim.GetPath())
    return UsdValidation.ValidationError(check, kind, [site], message)
