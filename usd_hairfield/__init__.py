"""usd_hairfield: grow fur, hair and grass on USD meshes from constrained tangent vector fields.

Importing the package registers its USD schema plugin (HairFieldAPI, HairFieldRegionAPI,
HairTypeAPI) and its validators (keyword ``hairfield``) with USD. The studio-hook API::

    import usd_hairfield
    problems = usd_hairfield.validate("asset.usda")
    result = usd_hairfield.process("shot.usda", bake_maps=True)

The heavy modules (scipy, the stages) load on first use, so ``usdhair --help`` stays fast.
"""

from .errors import (BudgetError, ConstraintError, HairFieldError, InputError, MapError,  # noqa: F401
                     OutputError, TopologyError)
from .schema.plugin import plugin_path, register_plugin

__version__ = "0.1.0"
__all__ = ["process", "validate", "inspect_file", "plugin_path", "HairFieldError"]

try:
    register_plugin()
except HairFieldError as _exc:  # e.g. imported inside a DCC after USD built its schema registry
    import logging

    logging.getLogger(__name__).warning("%s", _exc)

from .validation import register_validators  # noqa: E402  (cheap: checks load on first use)

register_validators()

_LAZY = {"process": ("pipeline", "process"), "ProcessResult": ("pipeline", "ProcessResult"),
         "validate": ("validation", "validate"), "inspect_file": ("tools.inspect_coat", "inspect_file")}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attribute = _LAZY[name]
        return getattr(importlib.import_module(f"{__name__}.{module}"), attribute)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
