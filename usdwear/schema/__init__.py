"""The WearAPI / WearStoryAPI codeless schemas: registration and typed accessors.

Registration happens on ``import usdwear``. USD reads schema plugins only once, when its
schema registry first initialises (first stage opened or schema queried), so usdwear must be
imported before that, or ``PXR_PLUGINPATH_NAME`` must include :data:`PLUGIN_DIR` (see
``usdwear plugin-path``).
"""

from __future__ import annotations

import logging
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


def _too_late_message() -> str:
    return (
        "usdwear's WearAPI schema could not be registered: USD's schema registry was "
        "already initialised (a stage was opened or a schema queried before "
        "'import usdwear'). Import usdwear before opening any stage, or set "
        f"PXR_PLUGINPATH_NAME={PLUGIN_DIR} (printed by 'usdwear plugin-path') before "
        "starting the application (Houdini, Maya, Kit: in its launcher environment)."
    )


def register() -> bool:
    """Register the schema plugin with USD; True if USD knows WearAPI afterwards.

    Never raises: in a DCC that opened a stage before ``import usdwear`` it is too late to
    register, and the import must not break the host. A warning then says exactly what to
    set, and :func:`require_registered` raises the same text when usdwear is used.
    """
    from pxr import Plug

    try:
        Plug.Registry().RegisterPlugins(str(PLUGIN_DIR))
        registered = schema_is_registered()
    except Exception as error:  # a host's broken plugin setup must not break the import
        logging.getLogger(__name__).warning("usdwear schema registration failed: %s", error)
        return False
    if not registered:
        logging.getLogger(__name__).warning("%s", _too_late_message())
    return registered


def require_registered() -> None:
    """Raise SchemaRegistrationError (saying what to set) if USD does not know WearAPI."""
    if not schema_is_registered():
        raise SchemaRegistrationError(_too_late_message())
