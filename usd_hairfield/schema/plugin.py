"""Finding and registering the codeless USD schema plugin.

The plugin is a ``plugInfo.json`` whose ``Root`` is its own directory, beside
``schemas/generatedSchema.usda``. A source checkout has it at the repository root; a wheel carries a
copy of the same two files in ``usd_hairfield/_plugin`` (see ``pyproject.toml``). Either directory
can be given to ``PXR_PLUGINPATH_NAME`` for a USD process that never imports this package.
"""

from __future__ import annotations

from pathlib import Path

from pxr import Plug, Usd

from ..errors import HairFieldError
from . import tokens

_PLUGINFO = "plugInfo.json"


def plugin_path() -> Path:
    """The directory holding the plugin's ``plugInfo.json`` (what ``usdhair plugin-path`` prints).

    The installed copy (``usd_hairfield/_plugin``) wins over the repository root, so that a wheel
    never depends on where it was built.

    Raises
    ------
    HairFieldError
        Neither directory holds a ``plugInfo.json`` (a broken install).
    """
    package = Path(__file__).resolve().parents[1]
    for candidate in (package / "_plugin", package.parent):
        if (candidate / _PLUGINFO).is_file():
            return candidate
    raise HairFieldError(f"the USD plugin is missing: no {_PLUGINFO} in {package / '_plugin'} "
                         f"or {package.parent}; reinstall usd_hairfield")


def register_plugin() -> Plug.Plugin:
    """Register the schema plugin with USD, once; return it.

    Safe to call any number of times, and when ``PXR_PLUGINPATH_NAME`` already found the plugin
    (then that copy is kept).

    Raises
    ------
    HairFieldError
        The schemas are still unknown afterwards. USD builds its schema registry once, at the first
        stage or schema query of the process, so the plugin must be registered before that: import
        ``usd_hairfield`` first, or set ``PXR_PLUGINPATH_NAME``.
    """
    registry = Plug.Registry()
    plugin = registry.GetPluginWithName(tokens.PLUGIN_NAME)
    if plugin is None:
        registry.RegisterPlugins(str(plugin_path()))
        plugin = registry.GetPluginWithName(tokens.PLUGIN_NAME)
    if plugin is None or Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(tokens.HAIR_FIELD_API) is None:
        raise HairFieldError(
            f"USD does not know {tokens.HAIR_FIELD_API}: its schema registry was built before the "
            f"usd_hairfield plugin was registered; import usd_hairfield before using pxr.Usd, or set "
            f"PXR_PLUGINPATH_NAME to the output of `usdhair plugin-path`")
    return plugin
