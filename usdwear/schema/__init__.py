"""The WearAPI / WearStoryAPI codeless schemas: registration and typed accessors.

Registration happens on ``import usdwear``. USD reads schema plugins only once, when its
schema registry first initialises (first stage opened or schema queried), so usdwear must be
imported before that, or ``PXR_PLUGINPATH_NAME`` must include :data:`PLUGIN_DIR` (see
``usdwear plugin-path``).
"""

from __future__ import annotations

from pathlib import Path

from usdwear.errors import SchemaRegistrationError

#: folder holding plugInfo.json + generatedSchema.usda, for PXR_PLUGINPATH_NAME
PLUGIN_DIR = Path(__file__).resolve().parent / "plugin" / "usdWear"

WEAR_API = "WearAPI"
WEAR_STORY_API = "WearStoryAPI"


def schema_is_registered() -> bool:
    """True when USD's schema registry knows WearAPI (may initialise the registry)."""
    from pxr import Usd

    return Usd.SchemaRegistry().FindAppliedAPIPrimDefinition(WEAR_API) is not None


def register() -> None:
    """Register the schema plugin with USD, or raise if it is too late to do so."""
    from pxr import Plug

    Plug.Registry().RegisterPlugins(str(PLUGIN_DIR))
    if not schema_is_registered():
        raise SchemaRegistrationError(
            "usdwear's WearAPI schema could not be registered: USD's schema registry was "
            "already initialised (a stage was opened or a schema queried before "
            "'import usdwear'). Import usdwear before opening any stage, or set "
            f"PXR_PLUGINPATH_NAME={PLUGIN_DIR} (printed by 'usdwear plugin-path') before "
            "starting Python."
        )
